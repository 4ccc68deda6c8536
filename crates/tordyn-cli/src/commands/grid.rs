//! `A:B:STEP` ranges and defaults shared by the frequency-response commands.

use std::str::FromStr;

use tordyn_core::model::StationId;
use tordyn_core::Model;

use crate::InputError;

/// An inclusive range `A:B:STEP`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    pub start: f64,
    pub end: f64,
    pub step: f64,
}

impl FromStr for Range {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let parts: Vec<&str> = s.split(':').collect();
        let bad =
            || format!("`{s}` is not a range A:B:STEP with A < B and STEP > 0 (e.g. 0:150:0.1)");
        if parts.len() != 3 {
            return Err(bad());
        }
        let v: Vec<f64> = parts
            .iter()
            .map(|p| p.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| bad())?;
        let r = Range {
            start: v[0],
            end: v[1],
            step: v[2],
        };
        if !(r.start.is_finite()
            && r.end.is_finite()
            && r.step > 0.0
            && r.end > r.start
            && r.start >= 0.0)
        {
            return Err(bad());
        }
        if (r.end - r.start) / r.step > 1e6 {
            return Err(format!("`{s}` has more than a million points"));
        }
        Ok(r)
    }
}

impl Range {
    /// The grid points, end included (to rounding).
    pub fn values(&self) -> Vec<f64> {
        let n = ((self.end - self.start) / self.step + 1e-9).floor() as usize;
        (0..=n).map(|i| self.start + self.step * i as f64).collect()
    }
}

/// A band `A:B`.
pub fn parse_band(s: &str) -> Result<(f64, f64), String> {
    let parts: Vec<&str> = s.split(':').collect();
    let bad = || format!("`{s}` is not a band A:B in Hz with 0 <= A < B");
    if parts.len() != 2 {
        return Err(bad());
    }
    let a: f64 = parts[0].trim().parse().map_err(|_| bad())?;
    let b: f64 = parts[1].trim().parse().map_err(|_| bad())?;
    if !(a >= 0.0 && b > a && b.is_finite()) {
        return Err(bad());
    }
    Ok((a, b))
}

/// The excitation station: `--input`, else the station of the first load (the brake), else the
/// last station.
pub fn input_station(model: &Model, name: Option<&str>) -> anyhow::Result<StationId> {
    match name {
        Some(n) => model.station(n).ok_or_else(|| {
            InputError(format!(
                "no station named `{n}`; stations: {}",
                model
                    .stations
                    .iter()
                    .map(|s| s.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
            .into()
        }),
        None => Ok(model
            .loads
            .first()
            .map_or(model.stations.len() - 1, |l| l.station)),
    }
}

/// The response sensor: `--sensor`, else `torque-meter-I`, else the first sensor.
pub fn sensor_names(model: &Model, names: &[String]) -> anyhow::Result<Vec<String>> {
    if names.is_empty() {
        let default = model
            .sensor("torque-meter-I")
            .or(model.sensors.first())
            .ok_or_else(|| InputError("the model has no [[sensor]]".into()))?;
        return Ok(vec![default.name.clone()]);
    }
    for n in names {
        if model.sensor(n).is_none() {
            return Err(InputError(format!(
                "no sensor named `{n}`; sensors: {}",
                model
                    .sensors
                    .iter()
                    .map(|s| s.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
            .into());
        }
    }
    Ok(names.to_vec())
}

/// 0 Hz is evaluated just above it: a free train's static response to a torque is unbounded.
pub fn evaluable_hz(f: f64) -> f64 {
    f.max(1e-3)
}
