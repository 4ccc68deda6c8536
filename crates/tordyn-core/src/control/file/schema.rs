//! The control file as written: a serde mirror of the TOML with byte spans, nothing derived
//! (docs/control-file.md). `control::file` turns it into a checked [`super::ControlFile`].
//!
//! Strategy and scenario entries are flat tables whose keys depend on their `kind`: each is
//! read twice, first only its `name` and `kind` (so that a kind the registry does not build
//! is refused before its keys are judged), then with the union of every kind's keys under
//! `deny_unknown_fields`; a key of another kind is refused afterwards by name.

use serde::Deserialize;

use crate::model::schema::S;

/// Top level, first pass: the entries' names and kinds only.
#[derive(Debug, Deserialize)]
pub struct RawHeads {
    #[serde(default)]
    pub strategy: Vec<S<RawHead>>,
    #[serde(default)]
    pub scenario: Vec<S<RawHead>>,
}

/// `name` and `kind` of an entry (other keys ignored in this pass).
#[derive(Debug, Deserialize)]
pub struct RawHead {
    pub name: Option<S<String>>,
    pub kind: Option<S<String>>,
}

/// Top level of a control file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawControl {
    #[serde(rename = "loop")]
    pub sampled_loop: Option<S<RawLoop>>,
    #[serde(default)]
    pub sensor: Vec<S<RawSensor>>,
    #[serde(default)]
    pub strategy: Vec<S<RawStrategy>>,
    #[serde(default)]
    pub scenario: Vec<S<RawScenario>>,
    #[serde(default)]
    pub fault: Vec<S<RawFault>>,
    pub metrics: Option<S<RawMetrics>>,
    pub serve: Option<S<RawServe>>,
}

/// `[serve]`: the fail-safe of `tordyn serve` (docs/control-file.md).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawServe {
    pub safe_current_a: Option<S<RawSafeCurrent>>,
    pub silent_periods: Option<S<i64>>,
    #[serde(default)]
    pub range: Vec<S<RawRange>>,
}

/// `[serve] safe_current_a`: a current, A, or the name of one computed at start-up.
#[derive(Debug)]
pub enum RawSafeCurrent {
    /// A current, A (an integer is taken as that many amperes).
    Amperes(f64),
    /// The name of a current computed at start-up (checked in `serve.rs`).
    Named(String),
}

/// By hand rather than `#[serde(untagged)]`: a wrong type (`true`, a table) then says what is
/// allowed instead of "data did not match any variant".
impl<'de> Deserialize<'de> for RawSafeCurrent {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visitor;
        impl serde::de::Visitor<'_> for Visitor {
            type Value = RawSafeCurrent;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a current in A (a number >= 0) or \"open-loop-optimum\"")
            }
            fn visit_f64<E>(self, v: f64) -> Result<RawSafeCurrent, E> {
                Ok(RawSafeCurrent::Amperes(v))
            }
            fn visit_i64<E>(self, v: i64) -> Result<RawSafeCurrent, E> {
                Ok(RawSafeCurrent::Amperes(v as f64))
            }
            fn visit_u64<E>(self, v: u64) -> Result<RawSafeCurrent, E> {
                Ok(RawSafeCurrent::Amperes(v as f64))
            }
            fn visit_str<E>(self, v: &str) -> Result<RawSafeCurrent, E> {
                Ok(RawSafeCurrent::Named(v.to_string()))
            }
        }
        d.deserialize_any(Visitor)
    }
}

/// `[[serve.range]]`: the declared range of a loop sensor.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRange {
    pub sensor: S<String>,
    pub min: S<f64>,
    pub max: S<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawLoop {
    pub sampling_hz: Option<S<f64>>,
    pub sensors: Option<S<Vec<S<String>>>>,
    pub delay_s: Option<S<f64>>,
    pub slew_rate_a_per_s: Option<S<f64>>,
    pub seed: Option<S<i64>>,
    pub initial_current_a: Option<S<f64>>,
    pub friction: Option<S<bool>>,
    pub switch_threshold_a: Option<S<f64>>,
    #[serde(default)]
    pub measurement: Vec<S<RawMeasurement>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMeasurement {
    pub sensor: S<String>,
    pub noise_std: Option<S<f64>>,
    pub quantization_step: Option<S<f64>>,
    pub anti_alias_corner_hz: Option<S<f64>>,
}

/// A sensor the rig's measurement system adds to the model's (a station's speed or angle).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSensor {
    pub name: S<String>,
    pub kind: S<String>,
    pub station: S<String>,
}

/// The union of every strategy kind's keys (which belong to which kind:
/// [`crate::control::registry::KINDS`]).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawStrategy {
    pub name: S<String>,
    pub kind: S<String>,
    // constant
    pub current_a: Option<S<f64>>,
    // on-off
    pub speed_sensors: Option<S<Vec<String>>>,
    pub high_pass_corner_hz: Option<S<f64>>,
    pub low_current_a: Option<S<f64>>,
    pub high_current_a: Option<S<f64>>,
    // scheduled
    pub frequency_sensor: Option<S<String>>,
    pub map_sensor: Option<S<String>>,
    pub band_hz: Option<S<Vec<f64>>>,
    pub fallback_current_a: Option<S<f64>>,
    // clipped-optimal, lyapunov
    pub modes: Option<S<i64>>,
    pub design_current_a: Option<S<f64>>,
    pub variant: Option<S<String>>,
    pub energy_scale_j: Option<S<f64>>,
    pub torque_scale_nm: Option<S<f64>>,
}

impl RawStrategy {
    /// The kind-specific keys present, with their spans.
    pub fn present(&self) -> Vec<(&'static str, std::ops::Range<usize>)> {
        let mut v = Vec::new();
        let mut add = |key: &'static str, span: Option<std::ops::Range<usize>>| {
            if let Some(s) = span {
                v.push((key, s));
            }
        };
        add("current_a", self.current_a.as_ref().map(|x| x.span()));
        add(
            "speed_sensors",
            self.speed_sensors.as_ref().map(|x| x.span()),
        );
        add(
            "high_pass_corner_hz",
            self.high_pass_corner_hz.as_ref().map(|x| x.span()),
        );
        add(
            "low_current_a",
            self.low_current_a.as_ref().map(|x| x.span()),
        );
        add(
            "high_current_a",
            self.high_current_a.as_ref().map(|x| x.span()),
        );
        add(
            "frequency_sensor",
            self.frequency_sensor.as_ref().map(|x| x.span()),
        );
        add("map_sensor", self.map_sensor.as_ref().map(|x| x.span()));
        add("band_hz", self.band_hz.as_ref().map(|x| x.span()));
        add(
            "fallback_current_a",
            self.fallback_current_a.as_ref().map(|x| x.span()),
        );
        add("modes", self.modes.as_ref().map(|x| x.span()));
        add(
            "design_current_a",
            self.design_current_a.as_ref().map(|x| x.span()),
        );
        add("variant", self.variant.as_ref().map(|x| x.span()));
        add(
            "energy_scale_j",
            self.energy_scale_j.as_ref().map(|x| x.span()),
        );
        add(
            "torque_scale_nm",
            self.torque_scale_nm.as_ref().map(|x| x.span()),
        );
        v
    }
}

/// The union of every scenario kind's keys (which belong to which kind:
/// [`crate::control::scenario::SCENARIO_KINDS`]).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawScenario {
    pub name: S<String>,
    pub kind: S<String>,
    pub duration_s: Option<S<f64>>,
    pub dt_s: Option<S<f64>>,
    pub model: Option<S<String>>,
    pub drive: Option<S<String>>,
    pub metrics_from_s: Option<S<f64>>,
    // kind-specific
    pub frequency_hz: Option<S<f64>>,
    pub amplitude_nm: Option<S<f64>>,
    pub f0_hz: Option<S<f64>>,
    pub f1_hz: Option<S<f64>>,
    pub rate_hz_per_s: Option<S<f64>>,
    pub f2_hz: Option<S<f64>>,
    pub time_s: Option<S<f64>>,
    pub step_nm: Option<S<f64>>,
    pub width_s: Option<S<f64>>,
    pub ramp_s: Option<S<f64>>,
    pub boost_v: Option<S<f64>>,
    pub order: Option<S<f64>>,
    pub off_s: Option<S<f64>>,
    pub load_after_nm: Option<S<f64>>,
}

impl RawScenario {
    /// The kind-specific keys present, with their spans.
    pub fn present(&self) -> Vec<(&'static str, std::ops::Range<usize>)> {
        let keys: [(&'static str, &Option<S<f64>>); 14] = [
            ("frequency_hz", &self.frequency_hz),
            ("amplitude_nm", &self.amplitude_nm),
            ("f0_hz", &self.f0_hz),
            ("f1_hz", &self.f1_hz),
            ("rate_hz_per_s", &self.rate_hz_per_s),
            ("f2_hz", &self.f2_hz),
            ("time_s", &self.time_s),
            ("step_nm", &self.step_nm),
            ("width_s", &self.width_s),
            ("ramp_s", &self.ramp_s),
            ("boost_v", &self.boost_v),
            ("order", &self.order),
            ("off_s", &self.off_s),
            ("load_after_nm", &self.load_after_nm),
        ];
        keys.into_iter()
            .filter_map(|(k, v)| v.as_ref().map(|v| (k, v.span())))
            .collect()
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFault {
    pub time_s: S<f64>,
    pub kind: S<String>,
    pub target: Option<S<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMetrics {
    pub sensors: Option<S<Vec<S<String>>>>,
    pub threshold_nm: Option<S<f64>>,
    pub reference_sensor: Option<S<String>>,
    pub record_hz: Option<S<f64>>,
}
