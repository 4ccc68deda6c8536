//! The control file (issue 13 items 2-5; docs/control-file.md): the sampled loop, the
//! strategies, the scenarios, the faults and the metrics of a closed-loop comparison, in TOML.
//! Every error carries file, line and column, what was found and what is allowed, as the model
//! file's do ([`ModelError`]); unknown keys are refused with the allowed ones listed.
//!
//! What needs the model (sensor, damper and station names, admissible currents) is checked
//! when the runs are built; each entry keeps its line and column for those messages.

mod against;
pub mod bounds;
mod entries;
pub mod schema;
mod serve;

use std::collections::HashSet;
use std::ops::Range;

use serde::Serialize;

use super::registry::KINDS;
use super::sampled::{LoopSettings, Measurement};
use super::scenario::{Scenario, SCENARIO_KINDS};
use crate::limits::readable;
use crate::model::schema::S;
use crate::model::{Model, ModelError, ModelErrorKind as Kind};
pub use against::{CaseSteps, Places, MIN_RECORDED_SAMPLES, MIN_SCENARIO_STEPS};
use schema::*;
pub use serve::{ServeSection, DEFAULT_SILENT_PERIODS, OPEN_LOOP_OPTIMUM};

/// Place of an entry in the control file, 1-based.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Place {
    pub line: usize,
    pub column: usize,
}

/// Parameters of a strategy entry as written (which apply to which kind:
/// [`super::registry::KINDS`]).
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct StrategyParams {
    /// constant: the current of every damper, A (default 0).
    pub current_a: Option<f64>,
    /// on-off: per damper, the loop sensor of the shaft speed at its station.
    pub speed_sensors: Option<Vec<String>>,
    /// on-off: corner of the high-pass of the vibratory speed, Hz.
    pub high_pass_corner_hz: Option<f64>,
    /// on-off, lyapunov: the low and high currents, A.
    pub low_current_a: Option<f64>,
    pub high_current_a: Option<f64>,
    /// scheduled: the loop's torque sensor the frequency is estimated from.
    pub frequency_sensor: Option<String>,
    /// scheduled: the model sensor whose response the map i0(f) minimizes.
    pub map_sensor: Option<String>,
    /// scheduled: the frequency estimator's band, Hz (low, high).
    pub band_hz: Option<(f64, f64)>,
    /// scheduled: the current while no frequency is locked, A.
    pub fallback_current_a: Option<f64>,
    /// clipped-optimal, lyapunov: modes of the estimator's model (rigid mode included).
    pub modes: Option<usize>,
    /// clipped-optimal, lyapunov: the current whose viscous d the linear model takes, A.
    pub design_current_a: Option<f64>,
    /// clipped-optimal: `continuous` (clip and invert) or `on-off` (i_max or 0).
    pub variant: Option<String>,
    /// clipped-optimal: the LQR's energy scale, J, and damper-torque scale, N m.
    pub energy_scale_j: Option<f64>,
    pub torque_scale_nm: Option<f64>,
}

/// A `[[strategy]]` entry.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StrategyEntry {
    pub name: String,
    pub kind: String,
    pub params: StrategyParams,
    /// Place of its name.
    pub place: Place,
    /// Place of each parameter key the entry sets (its value).
    pub key_places: Vec<(&'static str, Place)>,
}

impl StrategyEntry {
    /// Where `key`'s value is written, else the entry's name.
    pub fn place_of(&self, key: &str) -> Place {
        self.key_places
            .iter()
            .find(|(k, _)| *k == key)
            .map_or(self.place, |(_, p)| *p)
    }

    /// Where an error `message` about this entry belongs: the first parameter key it names
    /// (a constant's current is its `current_a`), else the entry's name.
    pub fn place_for(&self, message: &str) -> Place {
        if self.kind == "constant" {
            return self.place_of("current_a");
        }
        self.key_places
            .iter()
            .find(|(k, _)| message.contains(k))
            .map_or(self.place, |(_, p)| *p)
    }
}

/// A `[[scenario]]` entry.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScenarioEntry {
    pub scenario: Scenario,
    pub place: Place,
    /// Place of its `dt_s` (None: the default step).
    pub dt_place: Option<Place>,
}

/// A `[[sensor]]` the control file adds to the model's (the rig's extra measurement points).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExtraSensor {
    pub name: String,
    /// `speed` or `angle`.
    pub kind: String,
    pub station: String,
    pub place: Place,
}

/// The `[metrics]` table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    /// Sensors the metrics are reported at (None: every torque sensor of the model).
    pub sensors: Option<Vec<String>>,
    /// Threshold of the time above threshold, N m (None: not reported).
    pub threshold_nm: Option<f64>,
    /// Sensor of the comparison figure and the ring-inertia study (None: the first metrics
    /// sensor).
    pub reference_sensor: Option<String>,
    /// Rate at which histories are recorded and the metrics taken, Hz (default 10 kHz; at
    /// most one sample per integration step).
    pub record_hz: f64,
}

/// A checked control file.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlFile {
    /// The file name as given (for messages).
    pub file: String,
    /// The loop's settings with the faults (initial currents: see
    /// [`ControlFile::loop_for`]).
    pub loop_settings: LoopSettings,
    /// Coil current of every damper at t = 0, A (None: 0 A).
    pub initial_current_a: Option<f64>,
    pub sensors: Vec<ExtraSensor>,
    pub strategies: Vec<StrategyEntry>,
    pub scenarios: Vec<ScenarioEntry>,
    pub metrics: Metrics,
    /// `[serve]`: the fail-safe of `tordyn serve`.
    pub serve: ServeSection,
    /// Where the entries checked against the model are.
    pub places: Places,
}

impl ControlFile {
    /// The loop settings for `model`: [`Self::loop_settings`] with the initial current given to
    /// each of the model's dampers.
    pub fn loop_for(&self, model: &Model) -> LoopSettings {
        let mut s = self.loop_settings.clone();
        if let Some(i) = self.initial_current_a {
            s.initial_current_a = vec![i; model.dampers.len()];
        }
        s
    }

    /// `file:line:column` of an entry.
    pub fn at(&self, place: Place) -> String {
        format!("{}:{}:{}", self.file, place.line, place.column)
    }
}

/// [`parse_control`] of the file's bytes: invalid UTF-8 is refused at its line and column.
pub fn parse_control_bytes(bytes: &[u8], file: &str) -> Result<ControlFile, ModelError> {
    parse_control(crate::model::utf8_source(bytes, file)?, file)
}

/// Parse and check a control file. `file` names the source in messages only.
pub fn parse_control(source: &str, file: &str) -> Result<ControlFile, ModelError> {
    let p = Parser { file, source };
    // First the kinds, so that an entry of an unimplemented kind is refused as such and not
    // for keys the union does not know yet.
    let heads: RawHeads =
        toml::from_str(source).map_err(|e| crate::model::toml_error(&e, file, source))?;
    for h in &heads.strategy {
        if let Some(kind) = &h.get_ref().kind {
            p.strategy_kind(kind)?;
        }
    }
    for h in &heads.scenario {
        if let Some(kind) = &h.get_ref().kind {
            p.scenario_kind(kind)?;
        }
    }
    let raw: RawControl =
        toml::from_str(source).map_err(|e| crate::model::toml_error(&e, file, source))?;
    p.control(raw)
}

pub(super) struct Parser<'a> {
    file: &'a str,
    source: &'a str,
}

pub(super) type Res<T> = Result<T, ModelError>;

impl Parser<'_> {
    pub(super) fn err(
        &self,
        kind: Kind,
        span: Range<usize>,
        msg: impl Into<String>,
        allowed: &str,
    ) -> ModelError {
        let allowed = (!allowed.is_empty()).then(|| allowed.to_string());
        ModelError::at(kind, self.file, self.source, span, msg, allowed)
    }

    pub(super) fn place(&self, span: Range<usize>) -> Place {
        let (line, column) = crate::model::error::line_column(self.source, span.start);
        Place { line, column }
    }

    fn strategy_kind(&self, kind: &S<String>) -> Res<()> {
        let k = kind.get_ref().as_str();
        match KINDS.iter().find(|x| x.0 == k) {
            Some((_, _, true)) => Ok(()),
            Some((_, _, false)) => Err(self.err(
                Kind::OutOfRange,
                kind.span(),
                format!("strategy kind `{k}` is not implemented in this build"),
                &format!("the implemented kinds {}", super::registry::implemented()),
            )),
            None => Err(self.err(
                Kind::OutOfRange,
                kind.span(),
                format!("unknown strategy kind `{k}`"),
                &format!(
                    "{} (implemented: {})",
                    quoted(KINDS.iter().map(|x| x.0)),
                    super::registry::implemented()
                ),
            )),
        }
    }

    fn scenario_kind(&self, kind: &S<String>) -> Res<()> {
        let k = kind.get_ref().as_str();
        if SCENARIO_KINDS.iter().any(|x| x.0 == k) {
            return Ok(());
        }
        Err(self.err(
            Kind::OutOfRange,
            kind.span(),
            format!("unknown scenario kind `{k}`"),
            &quoted(SCENARIO_KINDS.iter().map(|x| x.0)),
        ))
    }

    /// A number that must be finite and `> 0` (or `>= 0` with `zero_ok`), within the key's
    /// bounds ([`bounds::bounds_for`]).
    pub(super) fn number(&self, key: &str, v: &S<f64>, zero_ok: bool) -> Res<f64> {
        let x = *v.get_ref();
        let ok = x.is_finite() && (x > 0.0 || (zero_ok && x == 0.0));
        if ok && bounds::within(key, x, zero_ok) {
            return Ok(x);
        }
        let fallback = if zero_ok {
            "a finite number >= 0"
        } else {
            "a finite number > 0"
        };
        Err(self.err(
            Kind::OutOfRange,
            v.span(),
            format!("{key} = {} is out of range", readable(x)),
            &bounds::allowed(key, fallback, zero_ok, false),
        ))
    }

    pub(super) fn opt(&self, key: &str, v: &Option<S<f64>>, zero_ok: bool) -> Res<Option<f64>> {
        v.as_ref().map(|v| self.number(key, v, zero_ok)).transpose()
    }

    pub(super) fn finite(&self, key: &str, v: &Option<S<f64>>) -> Res<Option<f64>> {
        let Some(v) = v else { return Ok(None) };
        let x = *v.get_ref();
        if x.is_finite() && bounds::within(key, x, true) {
            return Ok(Some(x));
        }
        Err(self.err(
            Kind::OutOfRange,
            v.span(),
            format!("{key} = {} is out of range", readable(x)),
            &bounds::allowed(key, "a finite number", true, true),
        ))
    }

    /// An entry name: non-empty, unique among its kind, and usable in a file name.
    pub(super) fn name(
        &self,
        what: &str,
        name: &S<String>,
        seen: &mut HashSet<String>,
    ) -> Res<String> {
        let n = name.get_ref();
        let allowed = "a unique name of letters, digits, `.`, `_` and `-`";
        let max = crate::limits::MAX_NAME_CHARS;
        if n.chars().count() > max {
            return Err(self.err(
                Kind::OutOfRange,
                name.span(),
                format!(
                    "{what} name of {} characters is too long",
                    n.chars().count()
                ),
                &format!("at most {max} characters"),
            ));
        }
        if n.is_empty()
            || !n
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "._-".contains(c))
        {
            return Err(self.err(
                Kind::OutOfRange,
                name.span(),
                format!("{what} name `{n}` is empty or has characters a file name cannot"),
                allowed,
            ));
        }
        if !seen.insert(n.clone()) {
            return Err(self.err(
                Kind::Duplicate,
                name.span(),
                format!("duplicate {what} name `{n}`"),
                allowed,
            ));
        }
        Ok(n.clone())
    }

    /// Refuse the kind-specific keys that do not belong to `kind`.
    pub(super) fn own_keys(
        &self,
        what: &str,
        kind: &str,
        allowed: &[&str],
        present: Vec<(&'static str, Range<usize>)>,
    ) -> Res<()> {
        for (key, span) in present {
            if !allowed.contains(&key) {
                return Err(self.err(
                    Kind::UnknownKey,
                    span,
                    format!("`{key}` is not a key of {what} kind `{kind}`"),
                    &if allowed.is_empty() {
                        format!("no kind-specific keys for `{kind}`")
                    } else {
                        quoted(allowed.iter().copied())
                    },
                ));
            }
        }
        Ok(())
    }

    fn control(&self, raw: RawControl) -> Res<ControlFile> {
        self.referenced_names(&raw)?;
        let loop_settings = self.sampled_loop(raw.sampled_loop.as_ref())?;
        let mut sensors = Vec::new();
        let mut seen = HashSet::new();
        for s in &raw.sensor {
            let r = s.get_ref();
            let kind = r.kind.get_ref();
            if kind != "speed" && kind != "angle" {
                return Err(self.err(
                    Kind::OutOfRange,
                    r.kind.span(),
                    format!("sensor kind `{kind}` cannot be added by a control file"),
                    "`speed`, `angle` (torque sensors belong in the model file)",
                ));
            }
            sensors.push(ExtraSensor {
                name: self.name("sensor", &r.name, &mut seen)?,
                kind: kind.clone(),
                station: r.station.get_ref().clone(),
                place: self.place(s.span()),
            });
        }
        let mut strategies = Vec::new();
        let mut seen = HashSet::new();
        for s in &raw.strategy {
            strategies.push(self.strategy(s, &mut seen)?);
        }
        if strategies.is_empty() {
            return Err(self.err(
                Kind::Missing,
                0..0,
                "the control file has no [[strategy]]",
                "at least one [[strategy]] with name and kind",
            ));
        }
        let mut scenarios = Vec::new();
        let mut seen = HashSet::new();
        for s in &raw.scenario {
            scenarios.push(self.scenario(s, &mut seen)?);
        }
        if scenarios.is_empty() {
            return Err(self.err(
                Kind::Missing,
                0..0,
                "the control file has no [[scenario]]",
                "at least one [[scenario]] with name and kind",
            ));
        }
        let mut loop_settings = loop_settings;
        for f in &raw.fault {
            loop_settings
                .faults
                .push(self.fault(f, &loop_settings.sensors)?);
        }
        let metrics = self.metrics(raw.metrics.as_ref())?;
        let serve = self.serve(raw.serve.as_ref(), &loop_settings.sensors)?;
        let initial_current_a = match &raw.sampled_loop {
            Some(l) => self.opt("initial_current_a", &l.get_ref().initial_current_a, true)?,
            None => None,
        };
        self.delay_inside_scenarios(raw.sampled_loop.as_ref(), &scenarios)?;
        let places = self.places(&raw);
        Ok(ControlFile {
            file: self.file.to_string(),
            loop_settings,
            initial_current_a,
            sensors,
            strategies,
            scenarios,
            metrics,
            serve,
            places,
        })
    }

    fn sampled_loop(&self, raw: Option<&S<RawLoop>>) -> Res<LoopSettings> {
        let mut s = LoopSettings::default();
        let Some(raw) = raw else { return Ok(s) };
        let r = raw.get_ref();
        if let Some(v) = &r.sampling_hz {
            let f = self.number("sampling_hz", v, false)?;
            if f > super::sampled::MAX_SAMPLING_HZ {
                return Err(self.err(
                    Kind::OutOfRange,
                    v.span(),
                    format!("sampling_hz = {f} is above the loop's limit"),
                    &format!("0 < sampling_hz <= {}", super::sampled::MAX_SAMPLING_HZ),
                ));
            }
            s.sampling_hz = f;
        }
        if let Some(v) = &r.sensors {
            s.sensors = v.get_ref().iter().map(|n| n.get_ref().clone()).collect();
            let mut seen = HashSet::new();
            if let Some(d) = s.sensors.iter().find(|n| !seen.insert(n.as_str())) {
                return Err(self.err(
                    Kind::Duplicate,
                    v.span(),
                    format!("sensor `{d}` is listed twice"),
                    "each sensor once",
                ));
            }
        }
        s.delay_s = self.opt("delay_s", &r.delay_s, true)?.unwrap_or(0.0);
        if let Some(v) = &r.slew_rate_a_per_s {
            s.slew_rate_a_per_s = self.number("slew_rate_a_per_s", v, false)?;
        }
        if let Some(v) = &r.seed {
            s.seed = u64::try_from(*v.get_ref()).map_err(|_| {
                self.err(
                    Kind::OutOfRange,
                    v.span(),
                    format!("seed = {} is negative", v.get_ref()),
                    "an integer >= 0",
                )
            })?;
        }
        if let Some(v) = &r.friction {
            s.friction = *v.get_ref();
        }
        if let Some(v) = self.opt("switch_threshold_a", &r.switch_threshold_a, true)? {
            s.switch_threshold_a = v;
        }
        if !r.measurement.is_empty() {
            s.measurement = vec![Measurement::default(); s.sensors.len()];
            let mut seen = HashSet::new();
            for m in &r.measurement {
                let m = m.get_ref();
                let name = m.sensor.get_ref();
                let Some(k) = s.sensors.iter().position(|x| x == name) else {
                    return Err(self.err(
                        Kind::UnknownReference,
                        m.sensor.span(),
                        format!("measurement of `{name}`, which is not one of [loop] sensors"),
                        &quoted(s.sensors.iter().map(String::as_str)),
                    ));
                };
                if !seen.insert(k) {
                    return Err(self.err(
                        Kind::Duplicate,
                        m.sensor.span(),
                        format!("a second measurement of `{name}`"),
                        "one [[loop.measurement]] per sensor",
                    ));
                }
                let corner = self.opt("anti_alias_corner_hz", &m.anti_alias_corner_hz, false)?;
                s.measurement[k] = Measurement {
                    noise_std: self.opt("noise_std", &m.noise_std, true)?.unwrap_or(0.0),
                    quantization_step: self
                        .opt("quantization_step", &m.quantization_step, true)?
                        .unwrap_or(0.0),
                    anti_alias_time_constant_s: corner
                        .map_or(0.0, |f| 1.0 / (2.0 * std::f64::consts::PI * f)),
                };
            }
        }
        Ok(s)
    }

    fn strategy(&self, s: &S<RawStrategy>, seen: &mut HashSet<String>) -> Res<StrategyEntry> {
        let r = s.get_ref();
        let name = self.name("strategy", &r.name, seen)?;
        let kind = r.kind.get_ref().clone();
        let keys = KINDS.iter().find(|k| k.0 == kind).map_or(&[][..], |k| k.1);
        self.own_keys("strategy", &kind, keys, r.present())?;
        let params = StrategyParams {
            current_a: self.opt("current_a", &r.current_a, true)?,
            speed_sensors: r.speed_sensors.as_ref().map(|v| v.get_ref().clone()),
            high_pass_corner_hz: self.opt("high_pass_corner_hz", &r.high_pass_corner_hz, false)?,
            low_current_a: self.opt("low_current_a", &r.low_current_a, true)?,
            high_current_a: self.opt("high_current_a", &r.high_current_a, true)?,
            frequency_sensor: r.frequency_sensor.as_ref().map(|v| v.get_ref().clone()),
            map_sensor: r.map_sensor.as_ref().map(|v| v.get_ref().clone()),
            band_hz: match &r.band_hz {
                None => None,
                Some(b) => match b.get_ref()[..] {
                    [lo, hi] if lo > 0.0 && hi > lo && hi.is_finite() => Some((lo, hi)),
                    _ => {
                        return Err(self.err(
                            Kind::OutOfRange,
                            b.span(),
                            format!(
                                "band_hz must be [low, high] with 0 < low < high, found {:?}",
                                b.get_ref()
                            ),
                            "two frequencies in Hz, e.g. [20.0, 150.0]",
                        ))
                    }
                },
            },
            fallback_current_a: self.opt("fallback_current_a", &r.fallback_current_a, true)?,
            modes: match &r.modes {
                None => None,
                Some(m) if (2..=64).contains(m.get_ref()) => Some(*m.get_ref() as usize),
                Some(m) => {
                    return Err(self.err(
                        Kind::OutOfRange,
                        m.span(),
                        format!("modes must be 2 to 64, found {}", m.get_ref()),
                        "an integer from 2 to 64 (the rigid mode counts)",
                    ))
                }
            },
            design_current_a: self.opt("design_current_a", &r.design_current_a, true)?,
            variant: match &r.variant {
                None => None,
                Some(v) if ["continuous", "on-off"].contains(&v.get_ref().as_str()) => {
                    Some(v.get_ref().clone())
                }
                Some(v) => {
                    return Err(self.err(
                        Kind::OutOfRange,
                        v.span(),
                        format!("unknown variant `{}`", v.get_ref()),
                        "`continuous` or `on-off`",
                    ))
                }
            },
            energy_scale_j: self.opt("energy_scale_j", &r.energy_scale_j, false)?,
            torque_scale_nm: self.opt("torque_scale_nm", &r.torque_scale_nm, false)?,
        };
        Ok(StrategyEntry {
            name,
            kind,
            params,
            place: self.place(r.name.span()),
            key_places: r
                .present()
                .into_iter()
                .map(|(k, span)| (k, self.place(span)))
                .collect(),
        })
    }
}

/// "`a`, `b`, `c`".
pub(super) fn quoted<'a>(items: impl Iterator<Item = &'a str>) -> String {
    items
        .map(|s| format!("`{s}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_bounds;
