//! The study file: every key optional, every value checked where it enters with the file's line
//! and column, and the whole study's work bounded before its first step runs.

use std::ops::Range;
use std::path::Path;

use serde::Deserialize;
use toml::Spanned;
use tordyn_core::integration::steady::{damper_parameters, SteadySettings};
use tordyn_core::limits::readable;
use tordyn_core::model::error::line_column;
use tordyn_core::Model;

use super::StudySettings;
use crate::commands::grid::MAX_AXIS_POINTS;
use crate::commands::values::MAX_FREQUENCY_HZ;
use crate::InputError;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStudy {
    band_hz: Option<Spanned<[f64; 2]>>,
    frequency_step_hz: Option<Spanned<f64>>,
    currents_a: Option<Spanned<Vec<f64>>>,
    sensors: Option<Spanned<Vec<String>>>,
    load_amplitude_nm: Option<Spanned<f64>>,
}

/// Read and check a study file against the model (currents within every damper's
/// characteristic, known sensors, a band the sweep can run within its limits); the keys it
/// leaves out keep their value in `defaults` (the model's).
pub fn read(path: &Path, model: &Model, defaults: StudySettings) -> anyhow::Result<StudySettings> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path)
        .map_err(|e| InputError(format!("cannot read study file {file}: {e}")))?;
    let text = std::str::from_utf8(&bytes).map_err(|e| {
        let valid = std::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or_default();
        let (line, column) = line_column(valid, valid.len());
        InputError(format!("{file}:{line}:{column}: not valid UTF-8"))
    })?;
    let at = |span: Range<usize>, message: String| -> anyhow::Error {
        let (line, column) = line_column(text, span.start);
        InputError(format!("{file}:{line}:{column}: {message}")).into()
    };
    let raw: RawStudy = toml::from_str(text)
        .map_err(|e| at(e.span().unwrap_or(0..0), e.message().trim().to_string()))?;
    let mut s = defaults;
    if let Some(b) = raw.band_hz {
        let [f0, f1] = *b.get_ref();
        if !(f0 > 0.0 && f1 > f0 && f1 <= MAX_FREQUENCY_HZ) {
            return Err(at(
                b.span(),
                format!(
                    "band_hz = [{}, {}]; allowed: 0 < band_hz[0] < band_hz[1] <= {} Hz",
                    readable(f0),
                    readable(f1),
                    readable(MAX_FREQUENCY_HZ)
                ),
            ));
        }
        s.band_hz = [f0, f1];
        s.from_file.push("band_hz");
    }
    if let Some(step) = raw.frequency_step_hz {
        let x = *step.get_ref();
        let points = (s.band_hz[1] - s.band_hz[0]) / x + 1.0;
        if !(x > 0.0 && x.is_finite() && points <= MAX_AXIS_POINTS) {
            return Err(at(
                step.span(),
                format!(
                    "frequency_step_hz = {} Hz; allowed: a step > 0 giving at most {} frequencies over band_hz",
                    readable(x),
                    readable(MAX_AXIS_POINTS)
                ),
            ));
        }
        s.frequency_step_hz = x;
        s.from_file.push("frequency_step_hz");
    }
    if let Some(c) = raw.currents_a {
        if c.get_ref().is_empty() {
            return Err(at(
                c.span(),
                "currents_a is empty; allowed: at least one current, A".into(),
            ));
        }
        for &i in c.get_ref() {
            if !(i.is_finite() && i >= 0.0) {
                return Err(at(
                    c.span(),
                    format!(
                        "currents_a contains {}; allowed: finite currents >= 0 A",
                        readable(i)
                    ),
                ));
            }
            damper_parameters(model, i).map_err(|e| at(c.span(), format!("currents_a: {e}")))?;
        }
        s.currents_a = c.into_inner();
        s.from_file.push("currents_a");
    }
    if let Some(names) = raw.sensors {
        if let Some(bad) = names.get_ref().iter().find(|n| model.sensor(n).is_none()) {
            let known: Vec<&str> = model.sensors.iter().map(|s| s.name.as_str()).collect();
            return Err(at(
                names.span(),
                format!("no sensor named `{bad}`; sensors: {}", known.join(", ")),
            ));
        }
        s.sensors = names.into_inner();
        s.from_file.push("sensors");
    }
    if let Some(a) = raw.load_amplitude_nm {
        let x = *a.get_ref();
        if !(x.is_finite() && (0.0..=1e9).contains(&x)) {
            return Err(at(
                a.span(),
                format!("load_amplitude_nm = {}; allowed: 0 to 1e9 N m", readable(x)),
            ));
        }
        s.load_amplitude_nm = Some(x);
        s.from_file.push("load_amplitude_nm");
    }
    Ok(s)
}

/// The study's sweep (step 9) within the sweep's limits, checked before step 1.
pub fn check_work(s: &StudySettings) -> anyhow::Result<()> {
    let [f0, f1] = s.band_hz;
    let n = ((f1 - f0) / s.frequency_step_hz + 1e-9).floor() as usize;
    let freqs: Vec<f64> = (0..=n)
        .map(|k| f0 + s.frequency_step_hz * k as f64)
        .collect();
    let top = freqs.last().copied().unwrap_or(f1);
    crate::commands::sweep::check_work(&freqs, s.currents_a.len(), &SteadySettings::resolving(top))
        .map_err(|e| anyhow::Error::new(InputError(format!("study: {e}"))))
}
