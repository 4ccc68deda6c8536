//! The study's key numbers, read back from the steps' JSON and CSV results: what the report's
//! sentences are made of and what `study.json` carries under `results`.

use std::path::Path;

use serde::Serialize;
use tordyn_core::Model;

use crate::commands::study::{read_json, StudyRun};

/// A reduction of a peak is called a cut only from this factor on (the peak falls by at least
/// 20 %): below it, the report says by how much the peak fell and that it is no cut.
pub const CUT_FACTOR: f64 = 1.25;
/// A peak "moves" with current only by more than this fraction of its frequency (beyond the
/// sweep's grid at the paper's band).
pub const PEAK_SHIFT: f64 = 0.01;

/// One sensor's resonance peak at one current of the sweep.
#[derive(Debug, Clone, Serialize)]
pub struct Peak {
    pub current_a: f64,
    /// Peak amplitude at the load frequency (N m, rad/s or rad by the sensor's kind).
    pub amplitude: f64,
    pub frequency_hz: f64,
}

/// One sensor's peaks over the sweep's currents, and what they show.
#[derive(Debug, Clone, Serialize)]
pub struct SensorPeaks {
    pub sensor: String,
    /// `nm`, `rad_s` or `rad`.
    pub unit: String,
    pub peaks: Vec<Peak>,
    /// The lowest current's peak over the lowest peak of all currents.
    pub reduction: f64,
    /// The current of the lowest peak, A.
    pub best_current_a: f64,
    /// `reduction >= CUT_FACTOR`.
    pub is_cut: bool,
}

/// The mode a peak belongs to (the nearest free- or locked-ring frequency) and how far the
/// damper's rings move it.
#[derive(Debug, Clone, Serialize)]
pub struct PeakMode {
    pub mode: usize,
    pub free_hz: f64,
    pub locked_hz: f64,
    pub shift: f64,
    pub of_interest: bool,
}

/// The key numbers.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// The sensor of the FRF and the optimum.
    pub sensor: String,
    /// The excitation: the first load's name and station.
    pub load: Option<(String, String)>,
    /// The optimum with an ideal drive (optimize/optimum.json).
    pub optimum: serde_json::Value,
    /// The optimum with the motor in the loop, when it ran.
    pub optimum_with_motor: Option<serde_json::Value>,
    /// `optimum.reduction >= CUT_FACTOR`.
    pub optimum_is_cut: bool,
    /// The mode of the passive FRF peak.
    pub passive_peak_mode: Option<PeakMode>,
    /// The sweep's peaks per sensor.
    pub sweep: Vec<SensorPeaks>,
    /// The damping ratio's largest value along the root locus per mode, with its d:
    /// `(mode, d_nms_per_rad, damping_ratio)`.
    pub root_locus_best: Vec<(usize, f64, f64)>,
    /// The cut threshold used.
    pub cut_factor: f64,
}

/// The numbers of a JSON array (empty if it is none).
fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .into_iter()
        .flatten()
        .filter_map(|x| x.as_f64())
        .collect()
}

/// Peaks per (sensor, current) of the sweep.
fn sweep_peaks(out: &Path) -> anyhow::Result<Vec<SensorPeaks>> {
    let v = read_json(&out.join("sweep/sweep.json"))?;
    let mut by_sensor: Vec<SensorPeaks> = Vec::new();
    for c in v["curves"].as_array().into_iter().flatten() {
        let (Some(sensor), Some(current)) = (c["sensor"].as_str(), c["current_a"].as_f64()) else {
            continue;
        };
        let Some(unit) = ["nm", "rad_s", "rad"]
            .into_iter()
            .find(|u| c.get(format!("amplitude_{u}")).is_some())
        else {
            continue;
        };
        let (f, a) = (
            floats(&c["frequency_hz"]),
            floats(&c[format!("amplitude_{unit}")]),
        );
        let Some((k, &peak)) = a.iter().enumerate().max_by(|x, y| x.1.total_cmp(y.1)) else {
            continue;
        };
        // The refined peak where the sweep found one, else the grid's highest point.
        let refined = &c["peak"];
        let (peak, peak_hz) = match (
            refined[format!("amplitude_{unit}")].as_f64(),
            refined["frequency_hz"].as_f64(),
        ) {
            (Some(a), Some(f)) => (a, f),
            _ => (peak, f[k]),
        };
        let peak = Peak {
            current_a: current,
            amplitude: peak,
            frequency_hz: peak_hz,
        };
        match by_sensor.iter_mut().find(|s| s.sensor == sensor) {
            Some(s) => s.peaks.push(peak),
            None => by_sensor.push(SensorPeaks {
                sensor: sensor.into(),
                unit: unit.into(),
                peaks: vec![peak],
                reduction: 1.0,
                best_current_a: current,
                is_cut: false,
            }),
        }
    }
    for s in &mut by_sensor {
        s.peaks.sort_by(|a, b| a.current_a.total_cmp(&b.current_a));
        let best = s
            .peaks
            .iter()
            .min_by(|a, b| a.amplitude.total_cmp(&b.amplitude))
            .expect("a sensor has a peak");
        s.best_current_a = best.current_a;
        s.reduction = s.peaks[0].amplitude / best.amplitude;
        s.is_cut = s.reduction >= CUT_FACTOR;
    }
    Ok(by_sensor)
}

/// Per mode, the largest damping ratio along the root locus and the d where it is reached.
fn root_locus_best(out: &Path) -> Vec<(usize, f64, f64)> {
    let Ok(text) = std::fs::read_to_string(out.join("optimize/root_locus.csv")) else {
        return Vec::new();
    };
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .map(|x| x.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    let mut best = Vec::new();
    for (col, name) in header.iter().enumerate() {
        let Some(mode) = name
            .strip_prefix("mode_")
            .and_then(|n| n.strip_suffix("_damping_ratio"))
            .and_then(|n| n.parse::<usize>().ok())
        else {
            continue;
        };
        let top = rows
            .iter()
            .filter_map(|r| Some((*r.first()?, *r.get(col)?)))
            .filter(|(_, z)| z.is_finite())
            .max_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((d, z)) = top {
            best.push((mode, d, z));
        }
    }
    best
}

/// Read the key numbers of a finished study in `out`.
pub fn summary(model: &Model, out: &Path, study: &StudyRun) -> anyhow::Result<Summary> {
    let optimum = read_json(&out.join("optimize/optimum.json"))?;
    let with_motor = out.join("optimize-motors/optimum.json");
    let optimum_with_motor = if study.machines && with_motor.exists() {
        Some(read_json(&with_motor)?)
    } else {
        None
    };
    let passive_peak_mode = optimum["passive_peak_frequency_hz"].as_f64().and_then(|f| {
        study
            .band
            .modes
            .iter()
            .min_by(|a, b| {
                let gap = |p: &tordyn_core::modal::band::ModePair| {
                    (p.free_hz - f).abs().min((p.locked_hz - f).abs())
                };
                gap(a).total_cmp(&gap(b))
            })
            .map(|p| PeakMode {
                mode: p.mode,
                free_hz: p.free_hz,
                locked_hz: p.locked_hz,
                shift: p.shift,
                of_interest: p.of_interest,
            })
    });
    let load = model
        .loads
        .first()
        .map(|l| (l.name.clone(), model.stations[l.station].name.clone()));
    Ok(Summary {
        sensor: optimum["peak_sensor"].as_str().unwrap_or("-").to_string(),
        load,
        optimum_is_cut: optimum["reduction"]
            .as_f64()
            .is_some_and(|r| r >= CUT_FACTOR),
        optimum,
        optimum_with_motor,
        passive_peak_mode,
        sweep: sweep_peaks(out)?,
        root_locus_best: root_locus_best(out),
        cut_factor: CUT_FACTOR,
    })
}
