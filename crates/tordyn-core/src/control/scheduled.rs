//! The `scheduled` strategy (physics-notes §6, adaptive scheduling of i0(f)): the open-loop
//! optimum as a function of the dominant excitation frequency. Before the run, the map i0(f)
//! of [`super::schedule`] (per frequency, the current that minimizes the FRF at that frequency,
//! the per-frequency form of eq. 5.1); during the run, the dominant frequency tracked online from
//! a measured torque by [`crate::signal::frequency_estimator`], and the set-points read off the
//! map at the estimate. While the estimator is not locked (start, no dominant frequency, the
//! sensor out) the dampers get the fallback current.

use super::sampled::{loop_sensor_index, LoopSettings};
use super::schedule::{optimum_map, MapProblem, OptimumMap};
use super::strategy::{check_currents, Sample, Strategy, StrategyError};
use crate::frequency_response::{evaluator, Path};
use crate::model::{Model, SensorKind};
use crate::signal::frequency_estimator::{EstimatorSettings, FrequencyEstimator};

/// Settings of [`Scheduled`].
#[derive(Debug, Clone, PartialEq)]
pub struct ScheduledSettings {
    /// The loop sensor (a torque) the frequency is estimated from; None: the loop's first
    /// torque sensor.
    pub frequency_sensor: Option<String>,
    /// The model sensor whose response the map minimizes; None: the frequency sensor.
    pub map_sensor: Option<String>,
    /// Station of the load input of the map's FRF; None: the model's first load.
    pub input_station: Option<String>,
    /// The map's frequency grid, Hz (strictly increasing); between grid points the current is
    /// interpolated linearly, outside it held at the end values.
    pub map_frequency_hz: Vec<f64>,
    /// Band of the frequency estimator, Hz (its band-pass pre-filter; excitation frequencies
    /// outside it are not tracked).
    pub band_hz: (f64, f64),
    /// Load periods the estimator averages over (its settling time grows with them).
    pub periods: usize,
    /// Current while no frequency is locked, A (same for every damper).
    pub fallback_current_a: f64,
    /// One current per damper (coordinate descent) instead of one common current.
    pub per_damper: bool,
}

impl Default for ScheduledSettings {
    fn default() -> Self {
        ScheduledSettings {
            frequency_sensor: None,
            map_sensor: None,
            input_station: None,
            map_frequency_hz: (2..=300).map(|k| 0.5 * k as f64).collect(),
            band_hz: (20.0, 150.0),
            periods: 6,
            fallback_current_a: 0.0,
            per_damper: false,
        }
    }
}

/// The `scheduled` strategy: i(t) = i0(f_est(t)).
pub struct Scheduled {
    estimator: FrequencyEstimator,
    map: OptimumMap,
    /// Index of the frequency sensor among the loop's sensors.
    sensor_index: usize,
    fallback_a: f64,
    /// Last estimate, Hz (NaN before the first lock), and whether it is locked.
    estimate_hz: f64,
    locked: bool,
}

impl Scheduled {
    /// The strategy for `model` in the loop `loop_settings`: computes the map i0(f) (an FRF per
    /// grid frequency and damper setting: the map's evaluation count is
    /// [`super::schedule::evaluations_per_frequency`] per frequency).
    pub fn new(
        model: &Model,
        loop_settings: &LoopSettings,
        settings: ScheduledSettings,
    ) -> Result<Self, StrategyError> {
        let err = |m: String| StrategyError::new(format!("scheduled: {m}"));
        let is_torque = |name: &str| {
            model
                .sensors
                .iter()
                .find(|s| s.name == name)
                .is_some_and(|s| matches!(s.kind, SensorKind::Torque { .. }))
        };
        let frequency_sensor = match &settings.frequency_sensor {
            Some(name) => name.clone(),
            None => loop_settings
                .sensors
                .iter()
                .find(|s| is_torque(s))
                .cloned()
                .ok_or_else(|| {
                    err("the loop has no torque sensor to estimate the frequency from".into())
                })?,
        };
        if !is_torque(&frequency_sensor) {
            return Err(err(format!(
                "`{frequency_sensor}` is not a torque sensor of the model"
            )));
        }
        let sensor_index = loop_sensor_index(loop_settings, &frequency_sensor).map_err(err)?;
        let map_name = settings.map_sensor.clone().unwrap_or(frequency_sensor);
        let map_sensor = model
            .sensors
            .iter()
            .find(|s| s.name == map_name)
            .ok_or_else(|| err(format!("the model has no sensor `{map_name}`")))?;
        let input =
            match &settings.input_station {
                Some(name) => model
                    .station(name)
                    .ok_or_else(|| err(format!("the model has no station `{name}`")))?,
                None => model.loads.first().map(|l| l.station).ok_or_else(|| {
                    err("the model has no load: name the map's input_station".into())
                })?,
            };
        check_currents(
            model,
            &vec![settings.fallback_current_a; model.dampers.len()],
        )
        .map_err(|e| err(format!("fallback_current_a: {e}")))?;
        let f_max = settings
            .map_frequency_hz
            .iter()
            .fold(0.0f64, |a, &f| a.max(f));
        let response = evaluator(model, Path::Fem, f_max).map_err(|e| err(e.to_string()))?;
        let map = optimum_map(
            model,
            response.as_ref(),
            &MapProblem {
                input,
                sensor: (map_sensor.name.clone(), map_sensor.kind),
                frequency_hz: settings.map_frequency_hz.clone(),
                per_damper: settings.per_damper,
            },
        )
        .map_err(|e| err(e.to_string()))?;
        let mut estimator_settings =
            EstimatorSettings::new(1.0 / loop_settings.sampling_hz, settings.band_hz);
        estimator_settings.periods = settings.periods;
        let estimator =
            FrequencyEstimator::new(estimator_settings).map_err(|e| err(e.to_string()))?;
        Ok(Scheduled {
            estimator,
            map,
            sensor_index,
            fallback_a: settings.fallback_current_a,
            estimate_hz: f64::NAN,
            locked: false,
        })
    }

    /// The map i0(f) the strategy follows.
    pub fn map(&self) -> &OptimumMap {
        &self.map
    }

    /// The estimator's settling time at `frequency_hz`, s (its documented bound).
    pub fn settling_time_s(&self, frequency_hz: f64) -> f64 {
        self.estimator.settling_time_s(frequency_hz)
    }

    /// The estimator's lag behind a frequency sweep at `frequency_hz`, s: the estimate is the
    /// swept frequency of that long ago.
    pub fn tracking_lag_s(&self, frequency_hz: f64) -> f64 {
        self.estimator.tracking_lag_s(frequency_hz)
    }
}

impl Strategy for Scheduled {
    fn name(&self) -> &'static str {
        "scheduled"
    }

    fn reset(&mut self) {
        self.estimator.reset();
        self.estimate_hz = f64::NAN;
        self.locked = false;
    }

    fn update(&mut self, sample: &Sample<'_>, setpoints_a: &mut [f64]) {
        if sample.valid[self.sensor_index] {
            self.estimator.update(sample.measured[self.sensor_index]);
        }
        // A dropped-out sensor stops the crossings: the estimator unlocks after two periods.
        self.locked = sample.valid[self.sensor_index] && self.estimator.locked();
        if self.locked {
            self.estimate_hz = self.estimator.estimate_hz();
            self.map.currents_at(self.estimate_hz, setpoints_a);
        } else {
            setpoints_a.fill(self.fallback_a);
        }
    }

    fn diagnostic_names(&self) -> Vec<String> {
        vec!["estimated_frequency_hz".into(), "locked".into()]
    }

    fn healthy(&self) -> bool {
        self.estimator.is_finite()
    }

    fn diagnostics(&self, out: &mut [f64]) {
        out[0] = self.estimate_hz;
        out[1] = if self.locked { 1.0 } else { 0.0 };
    }
}
