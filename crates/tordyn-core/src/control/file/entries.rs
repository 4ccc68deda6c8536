//! The `[[scenario]]` and `[[fault]]` entries of the control file (docs/control-file.md), and
//! its `[[sensor]]` entries added to a model.

use std::collections::HashSet;

use super::schema::{RawFault, RawMetrics, RawScenario};
use super::{quoted, Metrics, Parser, Res, ScenarioEntry};
use crate::control::sampled::{Fault, FaultKind};
use crate::control::scenario::{
    DriveChoice, Scenario, ScenarioKind, StructuralChoice, SCENARIO_KINDS,
};
use crate::model::schema::S;
use crate::model::ModelErrorKind as Kind;
use crate::model::{Model, Sensor, SensorKind};

use super::ControlFile;

impl Parser<'_> {
    pub(super) fn scenario(
        &self,
        s: &S<RawScenario>,
        seen: &mut HashSet<String>,
    ) -> Res<ScenarioEntry> {
        let r = s.get_ref();
        let name = self.name("scenario", &r.name, seen)?;
        let kind_name = r.kind.get_ref().clone();
        let keys = SCENARIO_KINDS
            .iter()
            .find(|k| k.0 == kind_name)
            .map_or(&[][..], |k| k.1);
        self.own_keys("scenario", &kind_name, keys, r.present())?;
        let duration_s = self.opt("duration_s", &r.duration_s, false)?.unwrap_or(2.0);
        let pos = |key: &str, v: &Option<S<f64>>, default: f64| -> Res<f64> {
            Ok(self.opt(key, v, false)?.unwrap_or(default))
        };
        // A time inside the run.
        let inside = |key: &str, v: &Option<S<f64>>, default: f64| -> Res<f64> {
            let t = self.opt(key, v, true)?.unwrap_or(default);
            if t < duration_s {
                return Ok(t);
            }
            Err(self.err(
                Kind::OutOfRange,
                v.as_ref().map_or(r.kind.span(), |v| v.span()),
                format!("{key} = {t} s is not inside the run of {duration_s} s"),
                &format!("0 <= {key} < duration_s"),
            ))
        };
        let kind = match kind_name.as_str() {
            "start-up" => ScenarioKind::StartUp,
            "run-up" => ScenarioKind::RunUp {
                ramp_s: pos("ramp_s", &r.ramp_s, 1.5)?,
                boost_v: self.opt("boost_v", &r.boost_v, true)?,
                order: pos("order", &r.order, 3.0)?,
                amplitude_nm: self.opt("amplitude_nm", &r.amplitude_nm, true)?,
            },
            "coast-down" => ScenarioKind::CoastDown {
                off_s: inside("off_s", &r.off_s, 0.1)?,
                load_after_nm: self.finite("load_after_nm", &r.load_after_nm)?,
            },
            "load-step" => ScenarioKind::LoadStep {
                time_s: inside("time_s", &r.time_s, 0.1)?,
                step_nm: self.finite("step_nm", &r.step_nm)?,
            },
            "load-impulse" => ScenarioKind::LoadImpulse {
                time_s: inside("time_s", &r.time_s, 0.1)?,
                amplitude_nm: self.finite("amplitude_nm", &r.amplitude_nm)?,
                width_s: pos("width_s", &r.width_s, 0.002)?,
            },
            "chirp" => ScenarioKind::Chirp {
                f0_hz: pos("f0_hz", &r.f0_hz, 40.0)?,
                f1_hz: pos("f1_hz", &r.f1_hz, 70.0)?,
                rate_hz_per_s: pos("rate_hz_per_s", &r.rate_hz_per_s, 15.0)?,
                amplitude_nm: self.opt("amplitude_nm", &r.amplitude_nm, true)?,
            },
            "two-tone" => ScenarioKind::TwoTone {
                f1_hz: self.opt("f1_hz", &r.f1_hz, false)?,
                f2_hz: self.opt("f2_hz", &r.f2_hz, false)?,
                amplitude_nm: self.opt("amplitude_nm", &r.amplitude_nm, true)?,
            },
            _ => ScenarioKind::Resonant {
                frequency_hz: self.opt("frequency_hz", &r.frequency_hz, false)?,
                amplitude_nm: self.opt("amplitude_nm", &r.amplitude_nm, true)?,
            },
        };
        let choice = |key: &str, v: &Option<S<String>>, values: &[&str]| -> Res<Option<usize>> {
            let Some(v) = v else { return Ok(None) };
            match values.iter().position(|x| x == v.get_ref()) {
                Some(k) => Ok(Some(k)),
                None => Err(self.err(
                    Kind::OutOfRange,
                    v.span(),
                    format!("{key} = `{}` is not one of the choices", v.get_ref()),
                    &quoted(values.iter().copied()),
                )),
            }
        };
        let structure = choice("model", &r.model, &["modal", "fem"])?
            .map(|k| [StructuralChoice::Modal, StructuralChoice::Fem][k]);
        let drive = choice("drive", &r.drive, &["machines", "ideal"])?
            .map(|k| [DriveChoice::Machines, DriveChoice::Ideal][k]);
        Ok(ScenarioEntry {
            scenario: Scenario {
                name,
                kind,
                duration_s,
                dt_s: self.opt("dt_s", &r.dt_s, false)?,
                structure,
                drive,
                metrics_from_s: inside("metrics_from_s", &r.metrics_from_s, 0.0)?,
            },
            place: self.place(r.name.span()),
            dt_place: r.dt_s.as_ref().map(|v| self.place(v.span())),
        })
    }

    pub(super) fn metrics(&self, raw: Option<&S<RawMetrics>>) -> Res<Metrics> {
        let mut m = Metrics {
            sensors: None,
            threshold_nm: None,
            reference_sensor: None,
            record_hz: 10_000.0,
        };
        let Some(raw) = raw else { return Ok(m) };
        let r = raw.get_ref();
        m.sensors = r
            .sensors
            .as_ref()
            .map(|v| v.get_ref().iter().map(|n| n.get_ref().clone()).collect());
        m.threshold_nm = self.opt("threshold_nm", &r.threshold_nm, true)?;
        m.reference_sensor = r.reference_sensor.as_ref().map(|v| v.get_ref().clone());
        if let (Some(list), Some(reference)) = (&m.sensors, &r.reference_sensor) {
            if !list.contains(reference.get_ref()) {
                return Err(self.err(
                    Kind::UnknownReference,
                    reference.span(),
                    format!(
                        "reference_sensor `{}` is not one of the metrics sensors",
                        reference.get_ref()
                    ),
                    &quoted(list.iter().map(String::as_str)),
                ));
            }
        }
        if let Some(v) = self.opt("record_hz", &r.record_hz, false)? {
            m.record_hz = v;
        }
        Ok(m)
    }

    pub(super) fn fault(&self, f: &S<RawFault>, loop_sensors: &[String]) -> Res<Fault> {
        let r = f.get_ref();
        let time_s = self.number("time_s", &r.time_s, true)?;
        let kinds = [
            "sensor-freeze",
            "sensor-dropout",
            "amplifier-power-loss",
            "controller-stops",
        ];
        let kind = r.kind.get_ref().as_str();
        let sensor = || -> Res<String> {
            let Some(t) = &r.target else {
                return Err(self.err(
                    Kind::Missing,
                    r.kind.span(),
                    format!("a `{kind}` fault needs target = \"<loop sensor>\""),
                    &quoted(loop_sensors.iter().map(String::as_str)),
                ));
            };
            if !loop_sensors.contains(t.get_ref()) {
                return Err(self.err(
                    Kind::UnknownReference,
                    t.span(),
                    format!("`{}` is not one of [loop] sensors", t.get_ref()),
                    &quoted(loop_sensors.iter().map(String::as_str)),
                ));
            }
            Ok(t.get_ref().clone())
        };
        let kind = match kind {
            "sensor-freeze" => FaultKind::SensorFreeze { sensor: sensor()? },
            "sensor-dropout" => FaultKind::SensorDropout { sensor: sensor()? },
            "amplifier-power-loss" => FaultKind::AmplifierPowerLoss {
                damper: r.target.as_ref().map(|t| t.get_ref().clone()),
            },
            "controller-stops" => {
                if let Some(t) = &r.target {
                    return Err(self.err(
                        Kind::Conflict,
                        t.span(),
                        "a `controller-stops` fault has no target",
                        "no `target` key",
                    ));
                }
                FaultKind::ControllerStops
            }
            other => {
                return Err(self.err(
                    Kind::OutOfRange,
                    r.kind.span(),
                    format!("unknown fault kind `{other}`"),
                    &quoted(kinds.into_iter()),
                ))
            }
        };
        Ok(Fault { time_s, kind })
    }
}

impl ControlFile {
    /// `model` with the control file's extra sensors added (an error names the entry's place
    /// and the model's stations or sensors).
    pub fn model_with_sensors(&self, model: &Model) -> Result<Model, String> {
        let mut m = model.clone();
        for s in &self.sensors {
            if m.sensors.iter().any(|x| x.name == s.name) {
                return Err(format!(
                    "{}: sensor `{}` is already a sensor of the model",
                    self.at(s.place),
                    s.name
                ));
            }
            let Some(station) = m.station(&s.station) else {
                let known: Vec<&str> = m.stations.iter().map(|x| x.name.as_str()).collect();
                return Err(format!(
                    "{}: sensor `{}`: the model has no station `{}` (it has: {})",
                    self.at(s.place),
                    s.name,
                    s.station,
                    known.join(", ")
                ));
            };
            let kind = match s.kind.as_str() {
                "speed" => SensorKind::Speed { station },
                _ => SensorKind::Angle { station },
            };
            m.sensors.push(Sensor {
                name: s.name.clone(),
                kind,
            });
        }
        Ok(m)
    }
}
