//! `A:B:STEP` ranges and defaults shared by the frequency-response commands.

use std::str::FromStr;

use tordyn_core::model::StationId;
use tordyn_core::Model;

use super::values::MAX_FREQUENCY_HZ;
use crate::InputError;
use tordyn_core::limits::readable;

/// An inclusive range `A:B:STEP`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    pub start: f64,
    pub end: f64,
    pub step: f64,
    /// Decimal places written in A and STEP: the grid points are rounded to them, so that
    /// `0:1:0.1` gives 0.3 and not 0.30000000000000004.
    pub decimals: Option<usize>,
}

/// Most points on one axis of a grid.
pub const MAX_AXIS_POINTS: f64 = 1e6;

impl FromStr for Range {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let parts: Vec<&str> = s.split(':').collect();
        let bad = || {
            format!("`{s}` is not a range A:B:STEP of finite numbers with 0 <= A < B and STEP > 0 (e.g. 0:150:0.1)")
        };
        if parts.len() != 3 {
            return Err(bad());
        }
        let v: Vec<f64> = parts
            .iter()
            .map(|p| p.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| bad())?;
        let decimals = |p: &str| -> Option<usize> {
            let p = p.trim();
            if p.contains(['e', 'E']) {
                return None;
            }
            Some(p.split_once('.').map_or(0, |(_, d)| d.len()))
        };
        let r = Range {
            start: v[0],
            end: v[1],
            step: v[2],
            decimals: match (decimals(parts[0]), decimals(parts[2])) {
                (Some(a), Some(b)) if a.max(b) <= 12 => Some(a.max(b)),
                _ => None,
            },
        };
        if !(r.start.is_finite()
            && r.end.is_finite()
            && r.step > 0.0
            && r.end > r.start
            && r.start >= 0.0)
        {
            return Err(bad());
        }
        let points = (r.end - r.start) / r.step + 1.0;
        // Written so that a NaN count (impossible after the checks above) would also refuse.
        if points.is_nan() || points > MAX_AXIS_POINTS {
            return Err(format!(
                "`{s}` has {} points, more than the {} one axis admits: choose a larger STEP",
                points.floor() as u64,
                readable(MAX_AXIS_POINTS)
            ));
        }
        Ok(r)
    }
}

impl Range {
    /// The grid points, end included (to rounding).
    pub fn values(&self) -> Vec<f64> {
        let n = ((self.end - self.start) / self.step + 1e-9).floor() as usize;
        (0..=n)
            .map(|i| {
                let x = self.start + self.step * i as f64;
                match self.decimals {
                    Some(d) => format!("{x:.d$}").parse().unwrap_or(x),
                    None => x,
                }
            })
            .collect()
    }

    /// Number of grid points.
    pub fn len(&self) -> usize {
        ((self.end - self.start) / self.step + 1e-9).floor() as usize + 1
    }

    /// Refuse a frequency range above [`MAX_FREQUENCY_HZ`] (`option` names it in the message).
    pub fn check_frequency(&self, option: &str) -> Result<(), InputError> {
        if self.end > MAX_FREQUENCY_HZ {
            return Err(InputError(format!(
                "{option}: frequencies up to {} Hz are admitted, found {} Hz",
                readable(MAX_FREQUENCY_HZ),
                readable(self.end)
            )));
        }
        Ok(())
    }

    /// Refuse a damper-coefficient range above 1e9 N m s/rad.
    pub fn check_damping(&self, option: &str) -> Result<(), InputError> {
        if self.end > 1e9 {
            return Err(InputError(format!(
                "{option}: damper coefficients up to 1e9 N m s/rad are admitted, found {}",
                readable(self.end)
            )));
        }
        Ok(())
    }
}

/// A band `A:B`, Hz, with 0 <= A < B <= [`MAX_FREQUENCY_HZ`].
pub fn parse_band(s: &str) -> Result<(f64, f64), String> {
    let parts: Vec<&str> = s.split(':').collect();
    let bad = || {
        format!(
            "`{s}` is not a band A:B in Hz with 0 <= A < B <= {}",
            readable(MAX_FREQUENCY_HZ)
        )
    };
    if parts.len() != 2 {
        return Err(bad());
    }
    let a: f64 = parts[0].trim().parse().map_err(|_| bad())?;
    let b: f64 = parts[1].trim().parse().map_err(|_| bad())?;
    if !(a >= 0.0 && b > a && b <= MAX_FREQUENCY_HZ) {
        return Err(bad());
    }
    // A band narrower than this cannot be scanned: the worst case is a maximum over frequency.
    if b - a < 1e-6 * b.max(1e-3) {
        return Err(format!(
            "`{s}` is too narrow to scan a worst case over frequency"
        ));
    }
    Ok((a, b))
}

/// The excitation station: `--input`, else the station of the first load, else the last
/// station.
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

/// The response sensor: `--sensor`, else the first torque sensor, else the first sensor (one
/// rule in every command and the study).
pub fn sensor_names(model: &Model, names: &[String]) -> anyhow::Result<Vec<String>> {
    if names.is_empty() {
        let default = model
            .sensors
            .iter()
            .find(|s| matches!(s.kind, tordyn_core::model::SensorKind::Torque { .. }))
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

/// The unit suffix of a sensor's values in result keys: `nm` (torque), `rad` (angle), `rad_s`
/// (speed), so that `amplitude_nm` never holds a speed.
pub fn unit_suffix(kind: &tordyn_core::model::SensorKind) -> &'static str {
    use tordyn_core::model::SensorKind;
    match kind {
        SensorKind::Torque { .. } => "nm",
        SensorKind::Angle { .. } => "rad",
        SensorKind::Speed { .. } => "rad_s",
    }
}
