//! Settings of the sampled-data control loop (issue 13 items 1 and 5; docs/closed-loop.md):
//! sampling, the measurement model of each sensor (anti-alias filter, noise, quantization),
//! the computation/communication delay, the amplifier's slew limit and the faults; and the
//! measurement chain that turns true sensor values into what the controller reads.
//!
//! The loop itself runs inside the time integrator ([`crate::integration::simulate_controlled`]).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::Serialize;

use crate::damper::Characteristic;
use crate::integration::SimError;
use crate::model::{Model, SensorKind};

/// Highest sampling rate the loop accepts, Hz. The range ends at 20 kHz (the rig's
/// real-time computer); the loop admits twice that so that its convergence in the sampling
/// period can be checked (20 kHz against 40 kHz, tests/closed_loop.rs).
pub const MAX_SAMPLING_HZ: f64 = 40_000.0;

/// Measurement model of one sensor, applied in this order: a first-order anti-alias filter
/// `T y' = u - y` on the true value u (integrated with the train at every integration step),
/// additive Gaussian noise at the sampling instant (the converter's), quantization to a step.
/// Every part is off at 0 (the default).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Measurement {
    /// Standard deviation of the additive noise, in the sensor's unit (N m, rad, rad/s).
    pub noise_std: f64,
    /// Quantization step, in the sensor's unit (the value read is `q round(y / q)`).
    pub quantization_step: f64,
    /// Time constant T of the anti-alias filter, s (corner `1 / (2 pi T)`).
    pub anti_alias_time_constant_s: f64,
}

/// What goes wrong, from a given time on.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum FaultKind {
    /// The sensor keeps reading the last value it was sampled at before the fault (the
    /// controller is not told: a frozen signal looks valid).
    SensorFreeze { sensor: String },
    /// The sensor reads 0 and is flagged invalid to the strategy ([`super::strategy::Sample`]).
    SensorDropout { sensor: String },
    /// The amplifier of one damper (None: of every damper) loses power: its command becomes 0
    /// and the coil current decays through the coil's L/R lag (no slew limit: the coil
    /// discharges through the freewheel path, not through the amplifier).
    AmplifierPowerLoss { damper: Option<String> },
    /// The controller stops answering. Fail-safe: the amplifier's watchdog expects a
    /// set-point every sampling period and drops its command to 0 A at the first one that does
    /// not arrive (set-points already sent still arrive after their delay), so the train falls
    /// back to the passive 0 A damper.
    ControllerStops,
}

/// A fault and the time it happens, s (it takes effect at the first integration step at or
/// after it; a sensor fault at the first sample at or after it).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fault {
    pub time_s: f64,
    pub kind: FaultKind,
}

/// Settings of a sampled-data loop.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopSettings {
    /// Sampling rate, Hz (default 1 kHz; at most [`MAX_SAMPLING_HZ`]). The sampling period
    /// must be a whole number of integration steps.
    pub sampling_hz: f64,
    /// Names of the model's sensors the controller reads, in the order of
    /// [`super::strategy::Sample::measured`].
    pub sensors: Vec<String>,
    /// Measurement model per sensor of `sensors` (empty: every sensor ideal).
    pub measurement: Vec<Measurement>,
    /// Seed of the noise generator (ChaCha8): the same seed gives the same run.
    pub seed: u64,
    /// Computation and communication delay, s (default 0): a set-point computed at the sample
    /// `t_k` reaches the amplifier at `t_k + delay`. A whole number of integration steps.
    pub delay_s: f64,
    /// Coil current of each damper at t = 0, A, also the amplifier's command until the first
    /// set-point arrives (empty: 0 A).
    pub initial_current_a: Vec<f64>,
    /// Slew limit of the amplifier's current, A/s (infinite: none, the default).
    pub slew_rate_a_per_s: f64,
    /// Whether the friction torque M_F(i) acts (false: the viscous part d(i) only).
    pub friction: bool,
    /// A change of a damper's amplifier command larger than this counts as a switching, A.
    pub switch_threshold_a: f64,
    pub faults: Vec<Fault>,
}

impl Default for LoopSettings {
    fn default() -> Self {
        LoopSettings {
            sampling_hz: 1000.0,
            sensors: Vec::new(),
            measurement: Vec::new(),
            seed: 0,
            delay_s: 0.0,
            initial_current_a: Vec::new(),
            slew_rate_a_per_s: f64::INFINITY,
            friction: true,
            switch_threshold_a: 0.05,
            faults: Vec::new(),
        }
    }
}

/// Index of a loop sensor by name, or a clear error.
pub(crate) fn loop_sensor_index(settings: &LoopSettings, name: &str) -> Result<usize, String> {
    settings
        .sensors
        .iter()
        .position(|s| s == name)
        .ok_or_else(|| {
            format!(
                "`{name}` is not one of the loop's sensors ({})",
                settings.sensors.join(", ")
            )
        })
}

/// The setting a failed [`LoopSettings::check`] is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopKey {
    /// The sampling rate (its period against the integration step).
    SamplingHz,
    /// The delay (a whole number of integration steps).
    DelayS,
    /// Loop sensor number k.
    Sensor(usize),
    /// The initial coil currents.
    InitialCurrentA,
    /// Fault number k.
    Fault(usize),
    /// A setting a control file bounds where it is written (measurement, slew rate, ...).
    Other,
}

/// The number of integration steps `dt_s` in `span_s`, if `span_s` is one (to 1e-9 of a step).
fn whole_steps(span_s: f64, dt_s: f64) -> Option<usize> {
    let n = span_s / dt_s;
    (n.is_finite() && n >= 0.0 && (n - n.round()).abs() <= 1e-9 * n.max(1.0))
        .then_some(n.round() as usize)
}

/// A fault resolved against the model: the step from which it acts.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum ResolvedFault {
    Freeze(usize),
    Dropout(usize),
    PowerLoss(Option<usize>),
    ControllerStops,
}

/// [`LoopSettings`] checked against a model and an integration step.
#[derive(Debug, Clone)]
pub(crate) struct ResolvedLoop {
    /// Model sensor of each loop sensor.
    pub sensors: Vec<SensorKind>,
    pub steps_per_sample: usize,
    pub delay_steps: usize,
    /// Largest admissible current per damper, A.
    pub max_current_a: Vec<f64>,
    pub initial_current_a: Vec<f64>,
    /// Faults sorted by the step they act from.
    pub faults: Vec<(usize, ResolvedFault, Fault)>,
}

impl LoopSettings {
    /// The sampling period the loop runs at over `model` with the integration step `dt_s`, s:
    /// a whole number of steps, as the loop itself computes it (integration::controlled), so
    /// that a remote controller is told the very period of the in-process run, bit for bit.
    /// The settings are checked as [`crate::integration::simulate_controlled`] checks them.
    pub fn sampling_period_s(&self, model: &Model, dt_s: f64) -> Result<f64, SimError> {
        let r = self.resolve(model, dt_s)?;
        Ok(r.steps_per_sample as f64 * dt_s)
    }

    /// Check the settings against `model` and the integration step `dt_s`.
    pub(crate) fn resolve(&self, model: &Model, dt_s: f64) -> Result<ResolvedLoop, SimError> {
        self.resolve_keyed(model, dt_s)
            .map_err(|(_, m)| SimError::Settings(m))
    }

    /// [`Self::resolve`]'s check alone, its error with the setting it is about (so that a
    /// control file can name the key's place).
    pub fn check(&self, model: &Model, dt_s: f64) -> Result<(), (LoopKey, String)> {
        self.resolve_keyed(model, dt_s).map(|_| ())
    }

    fn resolve_keyed(&self, model: &Model, dt_s: f64) -> Result<ResolvedLoop, (LoopKey, String)> {
        let bad_at = |k: LoopKey, m: String| Err((k, m));
        let bad = |m: String| bad_at(LoopKey::Other, m);
        if !(self.sampling_hz > 0.0 && self.sampling_hz <= MAX_SAMPLING_HZ) {
            return bad_at(
                LoopKey::SamplingHz,
                format!(
                    "the sampling rate must lie in (0, {MAX_SAMPLING_HZ}] Hz, found {} Hz",
                    self.sampling_hz
                ),
            );
        }
        let period_s = 1.0 / self.sampling_hz;
        let Some(steps_per_sample) = whole_steps(period_s, dt_s).filter(|&n| n >= 1) else {
            let n = (period_s / dt_s).ceil().max(1.0);
            return bad_at(
                LoopKey::SamplingHz,
                format!(
                "the sampling period {period_s:e} s is not a whole number of integration steps \
                 dt_s = {dt_s:e} s: choose dt_s = period / n, e.g. {:e} s (n = {n})",
                period_s / n
            ),
            );
        };
        // The set-point queue is sized from the delay: bounded before it is (as a control
        // file's delay_s is where it is written).
        let max_delay = crate::control::file::bounds::MAX_DELAY_S;
        if self.delay_s > max_delay {
            return bad_at(
                LoopKey::DelayS,
                format!("the delay {} s is above {max_delay} s", self.delay_s),
            );
        }
        let Some(delay_steps) = whole_steps(self.delay_s, dt_s) else {
            let below = (self.delay_s / dt_s).floor().max(0.0);
            return bad_at(
                LoopKey::DelayS,
                format!(
                    "the delay {} s must be >= 0 and a whole number of integration steps \
                     dt_s = {} s: the nearest such delays are {} and {} s (or set the \
                     scenario's dt_s to the period divided by a whole number that also \
                     divides the delay)",
                    self.delay_s,
                    crate::limits::readable(dt_s),
                    crate::limits::readable(below * dt_s),
                    crate::limits::readable((below + 1.0) * dt_s),
                ),
            );
        };
        let mut sensors = Vec::with_capacity(self.sensors.len());
        for (k, name) in self.sensors.iter().enumerate() {
            let Some(s) = model.sensors.iter().find(|s| &s.name == name) else {
                let known: Vec<&str> = model.sensors.iter().map(|s| s.name.as_str()).collect();
                return bad_at(
                    LoopKey::Sensor(k),
                    format!(
                    "the loop reads sensor `{name}`, which the model does not have (it has: {})",
                    known.join(", ")
                ),
                );
            };
            sensors.push(s.kind);
        }
        if !self.measurement.is_empty() && self.measurement.len() != self.sensors.len() {
            return bad(format!(
                "{} loop sensors need {} measurement models (or none)",
                self.sensors.len(),
                self.sensors.len()
            ));
        }
        for (m, name) in self.measurement.iter().zip(&self.sensors) {
            let fields = [
                ("noise_std", m.noise_std),
                ("quantization_step", m.quantization_step),
                ("anti_alias_time_constant_s", m.anti_alias_time_constant_s),
            ];
            for (key, v) in fields {
                if !(v.is_finite() && v >= 0.0) {
                    return bad(format!(
                        "sensor `{name}`: {key} must be finite and >= 0, found {v}"
                    ));
                }
            }
        }
        let nd = model.dampers.len();
        let max_current_a: Vec<f64> = model
            .dampers
            .iter()
            .map(|d| {
                Characteristic::new(&model.characteristics[d.characteristic])
                    .max_admissible_current_a()
            })
            .collect();
        let initial_current_a = if self.initial_current_a.is_empty() {
            vec![0.0; nd]
        } else if self.initial_current_a.len() == nd {
            self.initial_current_a.clone()
        } else {
            return bad(format!(
                "{nd} dampers need {nd} initial coil currents (or none)"
            ));
        };
        for ((i, max), d) in initial_current_a
            .iter()
            .zip(&max_current_a)
            .zip(&model.dampers)
        {
            if !(*i >= 0.0 && i <= max) {
                return bad_at(
                    LoopKey::InitialCurrentA,
                    format!(
                        "damper `{}`: initial coil current {i} A outside [0, {max}] A",
                        d.name
                    ),
                );
            }
        }
        if self.slew_rate_a_per_s.is_nan() || self.slew_rate_a_per_s <= 0.0 {
            return bad(format!(
                "the slew rate must be > 0 A/s (infinite: none), found {}",
                self.slew_rate_a_per_s
            ));
        }
        if !(self.switch_threshold_a.is_finite() && self.switch_threshold_a >= 0.0) {
            return bad(format!(
                "the switching threshold must be finite and >= 0 A, found {}",
                self.switch_threshold_a
            ));
        }
        let mut faults = Vec::with_capacity(self.faults.len());
        for (n, f) in self.faults.iter().enumerate() {
            let key = LoopKey::Fault(n);
            if !(f.time_s.is_finite() && f.time_s >= 0.0) {
                return bad_at(
                    key,
                    format!("a fault's time must be >= 0 s, found {}", f.time_s),
                );
            }
            let step = (f.time_s / dt_s - 1e-9).ceil().max(0.0) as usize;
            let resolved = match &f.kind {
                FaultKind::SensorFreeze { sensor } => {
                    ResolvedFault::Freeze(loop_sensor_index(self, sensor).map_err(|m| (key, m))?)
                }
                FaultKind::SensorDropout { sensor } => {
                    ResolvedFault::Dropout(loop_sensor_index(self, sensor).map_err(|m| (key, m))?)
                }
                FaultKind::AmplifierPowerLoss { damper: None } => ResolvedFault::PowerLoss(None),
                FaultKind::AmplifierPowerLoss { damper: Some(name) } => {
                    let Some(k) = model.dampers.iter().position(|d| &d.name == name) else {
                        let known: Vec<&str> =
                            model.dampers.iter().map(|d| d.name.as_str()).collect();
                        return bad_at(key, format!("a power-loss fault names damper `{name}`, which the model does not have (it has: {})", known.join(", ")));
                    };
                    ResolvedFault::PowerLoss(Some(k))
                }
                FaultKind::ControllerStops => ResolvedFault::ControllerStops,
            };
            faults.push((step, resolved, f.clone()));
        }
        faults.sort_by_key(|f| f.0);
        Ok(ResolvedLoop {
            sensors,
            steps_per_sample,
            delay_steps,
            max_current_a,
            initial_current_a,
            faults,
        })
    }
}

/// A first-order lag `T y' = u - y` advanced exactly for an input linear over each step (the
/// anti-alias filter; the strategies' running means). Exact for piecewise-linear input, so
/// its only error on a smooth input is the interpolation's, O(h^2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstOrderLag {
    /// T, s (0: y = u).
    pub time_constant_s: f64,
    /// Output y.
    pub value: f64,
    /// The input at the end of the last step.
    pub input: f64,
}

impl FirstOrderLag {
    /// A lag settled at `u` (its output equals the input, as after a long constant input).
    pub fn settled(time_constant_s: f64, u: f64) -> Self {
        FirstOrderLag {
            time_constant_s,
            value: u,
            input: u,
        }
    }

    /// Advance by `h_s` to input `u1` (linear from the last input): with `a = exp(-h/T)`,
    /// `y1 = a y0 + (1 - a) u0 + (u1 - u0) (1 - T (1 - a) / h)`. Returns y1.
    pub fn step(&mut self, u1: f64, h_s: f64) -> f64 {
        let t = self.time_constant_s;
        let u0 = self.input;
        self.input = u1;
        if t <= 0.0 {
            self.value = u1;
            return u1;
        }
        // 1 - a without cancellation for h << T.
        let one_minus_a = -(-h_s / t).exp_m1();
        self.value = (1.0 - one_minus_a) * self.value
            + one_minus_a * u0
            + (u1 - u0) * (1.0 - t * one_minus_a / h_s);
        self.value
    }
}

/// The measurement chain of a loop: per sensor its filter, noise, quantizer and fault state.
pub(crate) struct MeasurementChain {
    filters: Vec<FirstOrderLag>,
    models: Vec<Measurement>,
    noise: Vec<Option<Normal<f64>>>,
    rng: ChaCha8Rng,
    frozen: Vec<bool>,
    dropped: Vec<bool>,
    /// What each sensor read at the last sample.
    pub measured: Vec<f64>,
    /// Whether each sensor's reading is valid (false while dropped out).
    pub valid: Vec<bool>,
}

impl MeasurementChain {
    /// The chain of `settings` with every filter settled at the true values at t = 0 (as if the
    /// sensors had been reading the initial state for a long time).
    pub(crate) fn new(settings: &LoopSettings, true_at_start: &[f64]) -> Result<Self, SimError> {
        let n = settings.sensors.len();
        let models: Vec<Measurement> = if settings.measurement.is_empty() {
            vec![Measurement::default(); n]
        } else {
            settings.measurement.clone()
        };
        let noise = models
            .iter()
            .map(|m| {
                (m.noise_std > 0.0)
                    .then(|| Normal::new(0.0, m.noise_std))
                    .transpose()
                    .map_err(|e| SimError::Settings(format!("noise: {e}")))
            })
            .collect::<Result<_, _>>()?;
        Ok(MeasurementChain {
            filters: models
                .iter()
                .zip(true_at_start)
                .map(|(m, &u)| FirstOrderLag::settled(m.anti_alias_time_constant_s, u))
                .collect(),
            models,
            noise,
            rng: ChaCha8Rng::seed_from_u64(settings.seed),
            frozen: vec![false; n],
            dropped: vec![false; n],
            measured: vec![0.0; n],
            valid: vec![true; n],
        })
    }

    /// Advance the anti-alias filters over an integration step of `h_s` to the true values
    /// at its end.
    pub(crate) fn advance(&mut self, true_values: &[f64], h_s: f64) {
        for (f, &u) in self.filters.iter_mut().zip(true_values) {
            f.step(u, h_s);
        }
    }

    pub(crate) fn freeze(&mut self, sensor: usize) {
        self.frozen[sensor] = true;
    }

    pub(crate) fn drop_out(&mut self, sensor: usize) {
        self.dropped[sensor] = true;
    }

    /// Take a sample into `measured` and `valid`: filter output plus noise, quantized; held
    /// while frozen, 0 and invalid while dropped out. Noise is drawn, sensor by sensor, only
    /// for sensors with noise (so the stream of one sensor does not depend on the others').
    pub(crate) fn sample(&mut self) {
        for k in 0..self.filters.len() {
            let mut y = self.filters[k].value;
            if let Some(n) = &self.noise[k] {
                y += n.sample(&mut self.rng);
            }
            let q = self.models[k].quantization_step;
            if q > 0.0 {
                y = q * (y / q).round();
            }
            if self.dropped[k] {
                self.measured[k] = 0.0;
                self.valid[k] = false;
            } else if !self.frozen[k] {
                self.measured[k] = y;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lag_is_exact_for_a_ramp() {
        // T y' = u - y with u = r t, y(0) = 0: y = r (t - T (1 - exp(-t / T))).
        let (t_c, r) = (0.003, 2.0);
        let mut f = FirstOrderLag::settled(t_c, 0.0);
        let h = 1e-4;
        for k in 1..=100 {
            f.step(r * k as f64 * h, h);
        }
        let t = 100.0 * h;
        let exact = r * (t - t_c * (1.0 - (-t / t_c).exp()));
        // Exact for linear input: only rounding over 100 steps (values ~2e-2).
        assert!((f.value - exact).abs() < 1e-15, "{} vs {exact}", f.value);
    }
}
