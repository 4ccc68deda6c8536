//! `tordyn frf MODEL`: frequency response of the linearized train (friction neglected, as for
//! eq. 5.1): FRF curves for chosen d and the (f, d) surface of the paper's Fig. 7.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use rayon::prelude::*;
use tordyn_core::frequency_response::peak::{curve_peak, Peak};
use tordyn_core::frequency_response::surface::{frf_surface, DamperSetting, FrfSurface};
use tordyn_core::frequency_response::Path;
use tordyn_core::integration::steady::damper_parameters;
use tordyn_core::limits::readable;
use tordyn_core::modal::truncation::{Truncation, TruncationCheck};
use tordyn_core::model::SensorKind;
use tordyn_core::Model;

use super::band;
use super::grid::{evaluable_hz, input_station, sensor_names, Range};
use super::load_model;
use crate::output::plot::chart::{self, Axes, Series};
use crate::output::{self, OutputFile};
use crate::InputError;

/// How the frequency response is computed. The default is the hybrid model, as in every
/// command (`modal`, its time-domain form, where only that integrates).
#[derive(Clone, Copy, Debug, ValueEnum, Default)]
pub enum FrfModel {
    /// Finite elements (eq. 3.5).
    Fem,
    /// Hybrid model, exact dynamic stiffness (no truncation).
    #[default]
    Hybrid,
    /// Hybrid modal model (eq. 3.4).
    Modal,
}

impl FrfModel {
    pub fn path(self) -> Path {
        match self {
            FrfModel::Fem => Path::Fem,
            FrfModel::Hybrid => Path::Exact,
            FrfModel::Modal => Path::Modal,
        }
    }
}

#[derive(Args)]
pub struct FrfArgs {
    /// Model file (TOML).
    pub model: PathBuf,
    /// Structural model (the hybrid model by default, as in every command).
    #[arg(long = "model", value_enum, default_value_t = FrfModel::Hybrid)]
    pub structure: FrfModel,
    /// Frequency grid A:B:STEP, Hz (0 Hz is evaluated at 1 mHz) [default: the model's band,
    /// from its modes, a fifth of its grid step (0.1 Hz for a first mode of 50-100 Hz), coarser beyond 3000 points; see docs/tutorial.md,
    /// "Frequency band"].
    #[arg(long = "f", value_name = "A:B:STEP")]
    pub f: Option<Range>,
    /// Damper coefficient grid A:B:STEP, N m s/rad (the surface) [default: the coefficients
    /// the dampers' characteristics realize, in 100 steps].
    #[arg(long = "d", value_name = "A:B:STEP")]
    pub d: Option<Range>,
    /// Excitation station (default: the station of the first load, else the last station).
    #[arg(long)]
    pub input: Option<String>,
    /// Include the asynchronous motor's linearized electro-magnetic impedance at its operating
    /// point (default: an ideal drive, the paper's FRF).
    #[arg(long)]
    pub motors: bool,
    /// Response sensor (default: the first torque sensor, else the first sensor).
    #[arg(long)]
    pub sensor: Option<String>,
    /// Apply the grid value only to these dampers (repeatable); the others keep --others.
    #[arg(long, value_name = "DAMPER")]
    pub vary: Vec<String>,
    /// Coefficient of the dampers not varied, N m s/rad (default: their d at 0 A).
    #[arg(long, value_name = "D", value_parser = super::values::damping_nms_per_rad)]
    pub others: Option<f64>,
    /// d values of the FRF curves, N m s/rad (default: d at 0, 0.5 and 1 A, and the grid end).
    #[arg(long, value_delimiter = ',', value_parser = super::values::damping_nms_per_rad)]
    pub curves: Vec<f64>,
    /// Print frf.json's contents to standard output instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Output directory for frf.json, frf_curves.{csv,svg} and frf_surface.{csv,svg}
    /// (optional with --json).
    #[arg(long, value_name = "DIR", required_unless_present = "json")]
    pub out: Option<PathBuf>,
}

/// d of each damper's characteristic at `current_a`, if defined.
pub fn damping_at(model: &Model, current_a: f64) -> Option<Vec<f64>> {
    damper_parameters(model, current_a).ok().map(|(_, d, _)| d)
}

pub fn run(args: &FrfArgs) -> anyhow::Result<()> {
    let model = load_model(&args.model)?;
    if model.dampers.is_empty() {
        return Err(InputError(format!(
            "{} has no [[damper]]: nothing to vary",
            args.model.display()
        ))
        .into());
    }
    let f_grid = band::grid_or_default(args.f, &model, "frf", band::GridUse::Frf)?;
    f_grid.check_frequency("--f")?;
    let d_axis = match args.d {
        Some(d) => d,
        None => {
            let (start, end, step) =
                tordyn_core::frequency_response::surface::default_damping_axis_nms_per_rad(&model)
                    .ok_or_else(|| {
                        InputError(
                            "the dampers' characteristics realize d = 0 only: give the \
                             damping axis, --d A:B:STEP"
                                .into(),
                        )
                    })?;
            Range {
                start,
                end,
                step,
                decimals: None,
            }
        }
    };
    d_axis.check_damping("--d")?;
    let points = f_grid.len() as f64 * (d_axis.len() + args.curves.len().max(4)) as f64;
    tordyn_core::limits::check(
        "the FRF surface's (frequency, d) points",
        points,
        tordyn_core::limits::MAX_SURFACE_OUTPUT_POINTS as f64,
        "choose larger steps in --f or --d",
    )
    .map_err(|e| InputError(e.to_string()))?;
    let input = input_station(&model, args.input.as_deref())?;
    let sensor_name = sensor_names(&model, args.sensor.as_slice())?.remove(0);
    let sensor = model.sensor(&sensor_name).expect("checked").kind;
    let setting = if args.vary.is_empty() {
        DamperSetting::AllEqual
    } else {
        let mut vary = vec![false; model.dampers.len()];
        for v in &args.vary {
            let i = model
                .dampers
                .iter()
                .position(|d| &d.name == v)
                .ok_or_else(|| InputError(format!("no damper named `{v}`")))?;
            vary[i] = true;
        }
        let others = args
            .others
            .or_else(|| damping_at(&model, 0.0).map(|d| d[0]))
            .unwrap_or(0.0);
        DamperSetting::Some {
            vary,
            others_nms_per_rad: others,
        }
    };
    let freqs: Vec<f64> = f_grid.values();
    let evaluated: Vec<f64> = freqs.iter().map(|&f| evaluable_hz(f)).collect();
    let mut curve_d = args.curves.clone();
    if curve_d.is_empty() {
        for i in [0.0, 0.5, 1.0] {
            if let Some(d) = damping_at(&model, i) {
                curve_d.push(d[0]);
            }
        }
        curve_d.push(d_axis.end);
    }
    // One curve per coefficient: d at 1 A may equal the grid end (two columns of one name).
    curve_d.sort_by(f64::total_cmp);
    curve_d.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * b.abs().max(1.0));
    let d_grid = d_axis.values();
    let (response, truncation) = match args.structure.path() {
        Path::Modal => {
            // The curves' d and up to 11 values spread over the surface's d grid.
            let step = (d_grid.len() / 10).max(1);
            let mut checked: Vec<f64> = d_grid.iter().copied().step_by(step).collect();
            checked.extend(d_grid.last().copied());
            checked.extend(curve_d.iter().copied());
            let mut check = TruncationCheck::every_sensor(&model, input, evaluated.clone(), &[]);
            check.damper_settings = checked
                .iter()
                .map(|&d| setting.coefficients(model.dampers.len(), d))
                .collect();
            let (r, t) = super::structure::modal_frf_evaluator(&model, &check, args.motors)?;
            (r, Some(t))
        }
        path => (
            super::structure::frf_evaluator(&model, path, f_grid.end, args.motors)?,
            None,
        ),
    };
    let surface = frf_surface(
        response.as_ref(),
        model.dampers.len(),
        input,
        &sensor,
        &evaluated,
        &d_grid,
        &setting,
    )?;
    let curves = frf_surface(
        response.as_ref(),
        model.dampers.len(),
        input,
        &sensor,
        &evaluated,
        &curve_d,
        &setting,
    )?;
    if surface
        .amplitude
        .iter()
        .flatten()
        .chain(curves.amplitude.iter().flatten())
        .any(|v| !v.is_finite())
    {
        anyhow::bail!("the frequency response is not finite: numerical failure, nothing written");
    }
    // The phase of each curve (the Bode pair's second half): one complex response per
    // (frequency, curve d), unwrapped along frequency.
    let phases: Vec<Vec<f64>> = curves
        .d_nms_per_rad
        .iter()
        .map(|&d| {
            let c = setting.coefficients(model.dampers.len(), d);
            let raw: Vec<f64> = evaluated
                .par_iter()
                .map(|&f| {
                    response
                        .response(input, &sensor, &c, 2.0 * std::f64::consts::PI * f)
                        .map(|z| z.arg().to_degrees())
                        .unwrap_or(f64::NAN)
                })
                .collect();
            unwrap_degrees(&raw)
        })
        .collect();
    let unit = match sensor {
        SensorKind::Torque { .. } => "N m / N m",
        SensorKind::Angle { .. } => "rad / N m",
        SensorKind::Speed { .. } => "rad/s / N m",
    };
    let what = format!(
        "|{sensor_name} / torque at {}| [{unit}]",
        model.stations[input].name
    );
    let title = format!(
        "{}: FRF ({}), {}",
        model.name,
        args.structure.path().as_str(),
        what
    );
    let series: Vec<Series> = curves
        .d_nms_per_rad
        .iter()
        .zip(&curves.amplitude)
        .map(|(d, a)| {
            Series::line(
                format!("d = {d:.3} N m s/rad"),
                freqs.iter().copied().zip(a.iter().copied()).collect(),
            )
        })
        .collect();
    let mut axes = Axes::new(title.clone(), "Excitation frequency [Hz]", what.clone());
    axes.y_log = true;
    let phase_series: Vec<Series> = curves
        .d_nms_per_rad
        .iter()
        .zip(&phases)
        .map(|(d, p)| {
            Series::line(
                format!("d = {d:.3} N m s/rad"),
                freqs.iter().copied().zip(p.iter().copied()).collect(),
            )
        })
        .collect();
    let phase_axes = Axes::new(
        "",
        "Excitation frequency [Hz]",
        format!(
            "Phase of {sensor_name} / torque at {} [deg]",
            model.stations[input].name
        ),
    );
    // Every curve's peak found, not sampled: the grid's maxima and the model's resonances
    // refined to the resonance (an undamped one is unbounded).
    let resonances: Vec<f64> = band::of_model(&model, "frf")
        .map(|b| {
            b.modes
                .iter()
                .flat_map(|m| [m.free_hz, m.locked_hz])
                .collect()
        })
        .unwrap_or_default();
    let peak_of = |d: f64, a: &[f64]| -> anyhow::Result<Peak> {
        let c = setting.coefficients(model.dampers.len(), d);
        let mut at = |f: f64| {
            response
                .response(
                    input,
                    &sensor,
                    &c,
                    2.0 * std::f64::consts::PI * evaluable_hz(f),
                )
                .map(|z| z.norm())
        };
        curve_peak(&freqs, a, &resonances, &mut at)?
            .ok_or_else(|| anyhow::anyhow!("an empty frequency grid has no peak"))
    };
    let curve_peaks: Vec<Peak> = curves
        .d_nms_per_rad
        .iter()
        .zip(&curves.amplitude)
        .map(|(&d, a)| peak_of(d, a))
        .collect::<anyhow::Result<_>>()?;
    let surface_peaks: Vec<Peak> = surface
        .d_nms_per_rad
        .par_iter()
        .zip(&surface.amplitude)
        .map(|(&d, a)| peak_of(d, a))
        .collect::<anyhow::Result<_>>()?;
    // An unbounded peak (an undamped mode) is marked at the top of its curve, where the grid
    // cannot show it.
    let mut series = series;
    for ((p, a), s) in curve_peaks
        .iter()
        .zip(&curves.amplitude)
        .zip(series.iter_mut())
    {
        if p.unbounded {
            let top = a
                .iter()
                .copied()
                .filter(|v| v.is_finite())
                .fold(0.0, f64::max);
            s.label.push_str(" (peak unbounded)");
            axes.notes.push((
                (p.frequency_hz, top),
                format!(
                    "unbounded: undamped mode at {} Hz",
                    readable(p.frequency_hz)
                ),
            ));
        }
    }
    let mut json = serde_json::json!({
        "model": model.name,
        "structural_model": args.structure.path().as_str(),
        "sensor": sensor_name,
        "input_station": model.stations[input].name,
        "unit": unit,
        "motors": args.motors,
        "frequency_hz": freqs,
        "curves": curves.d_nms_per_rad.iter().zip(&curves.amplitude).zip(&phases).zip(&curve_peaks).map(|(((d, a), ph), p)| {
            serde_json::json!({
                "d_nms_per_rad": d,
                "amplitude": a,
                "phase_deg": ph,
                "peak": p,
            })
        }).collect::<Vec<_>>(),
        // The whole surface is in frf_surface.csv; here each d's peak.
        "surface_peaks": surface.d_nms_per_rad.iter().zip(&surface_peaks).map(|(d, p)| {
            serde_json::json!({ "d_nms_per_rad": d, "peak": p })
        }).collect::<Vec<_>>(),
    });
    // The modal path's truncation estimate; the key is left out for the exact paths (no null).
    if let Some(t) = &truncation {
        json["truncation"] = serde_json::json!({
            "modes": t.modes,
            "estimated_error": t.estimated_error,
        });
    }
    let json = serde_json::to_string_pretty(&json)?;
    let files = vec![
        OutputFile::new("frf.json", format!("{json}\n")),
        OutputFile::new("frf_curves.csv", curves_csv(&freqs, &curves)?),
        OutputFile::new(
            "frf_curves.svg",
            chart::svg(
                (1000, 900),
                1,
                &[(axes, series), (phase_axes, phase_series)],
            )?,
        ),
        OutputFile::new("frf_surface.csv", surface_csv(&freqs, &surface)?),
        OutputFile::new(
            "frf_surface.svg",
            output::plot::frf::surface_svg(
                &FrfSurface {
                    frequency_hz: freqs.clone(),
                    ..surface.clone()
                },
                &format!("{}: FRF surface over f and d (paper Fig. 7)", model.name),
                &what,
                400,
            )?,
        ),
    ];
    if !output::deliver(
        args.out.as_deref(),
        &files,
        args.json.then_some(json.as_str()),
    )? {
        return Ok(());
    }
    println!(
        "{} FRF at {} for a torque at {} ({} frequencies x {} damping values):",
        args.structure.path().as_str(),
        sensor_name,
        model.stations[input].name,
        freqs.len(),
        surface.d_nms_per_rad.len()
    );
    for (d, p) in curves.d_nms_per_rad.iter().zip(&curve_peaks) {
        if p.unbounded {
            println!(
                "  d = {d:>7.3} N m s/rad: peak unbounded (an undamped mode at {:.2} Hz)",
                p.frequency_hz
            );
        } else {
            println!(
                "  d = {d:>7.3} N m s/rad: peak {} {unit} at {:.2} Hz",
                tordyn_core::limits::readable(p.amplitude),
                p.frequency_hz
            );
        }
    }
    if let Some(t) = &truncation {
        println!("{}", truncation_line(t));
    }
    output::say_wrote(
        "frf.json, frf_curves.csv/.svg and frf_surface.csv/.svg",
        args.out.as_deref(),
    );
    Ok(())
}

/// The modal model's mode count and estimated truncation error, one line.
pub fn truncation_line(t: &Truncation) -> String {
    format!(
        "  modal model: {} modes (rigid included) with the static correction of the rest; \
         estimated truncation error {:.2e} of the peak |H| (target {:.0e}: largest over every \
         sensor, frequency and d checked against the exact path; worst at {}, {:.2} Hz, d = {} N m s/rad)",
        t.modes,
        t.estimated_error,
        t.target,
        t.worst_sensor,
        t.worst_frequency_hz,
        t.worst_damping_nms_per_rad
            .iter()
            .map(|d| tordyn_core::limits::readable(*d))
            .collect::<Vec<_>>()
            .join(", ")
    )
}

/// Phases in degrees without the +-360 jumps of `atan2` (each step taken as the smallest turn).
pub fn unwrap_degrees(raw: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(raw.len());
    let mut offset = 0.0;
    let mut last: Option<f64> = None;
    for &p in raw {
        if let (Some(prev), true) = (last, p.is_finite()) {
            let step = p + offset - prev;
            offset -= 360.0 * (step / 360.0).round();
        }
        let v = p + offset;
        if v.is_finite() {
            last = Some(v);
        }
        out.push(v);
    }
    out
}

fn curves_csv(freqs: &[f64], c: &FrfSurface) -> anyhow::Result<String> {
    output::csv_string(|w| {
        let mut header = vec!["frequency_hz".to_string()];
        header.extend(
            c.d_nms_per_rad
                .iter()
                .map(|d| format!("amplitude_at_d_{d}")),
        );
        w.write_record(&header)?;
        let mut fields = output::Fields::default();
        for (i, &f) in freqs.iter().enumerate() {
            fields.plain(w, f)?;
            for a in &c.amplitude {
                fields.number(w, a[i])?;
            }
            fields.end(w)?;
        }
        Ok(())
    })
}

fn surface_csv(freqs: &[f64], s: &FrfSurface) -> anyhow::Result<String> {
    output::csv_string(|w| {
        w.write_record(["d_nms_per_rad", "frequency_hz", "amplitude"])?;
        // The grid columns as `{x}`, each value formatted once.
        let plain = |v: &[f64]| v.iter().map(|x| format!("{x}")).collect::<Vec<_>>();
        let (ds, fs) = (plain(&s.d_nms_per_rad), plain(freqs));
        let mut fields = output::Fields::default();
        for (d, row) in ds.iter().zip(&s.amplitude) {
            for (f, &a) in fs.iter().zip(row) {
                w.write_field(d)?;
                w.write_field(f)?;
                fields.number(w, a)?;
                fields.end(w)?;
            }
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn unwrapping_removes_the_atan2_jumps_only() {
        // A phase falling steadily through -180 deg, as atan2 reports it.
        let raw = [-170.0, -179.0, 172.0, 160.0, f64::NAN, 100.0];
        let u = super::unwrap_degrees(&raw);
        assert_eq!(&u[..4], &[-170.0, -179.0, -188.0, -200.0]);
        assert!(u[4].is_nan());
        assert_eq!(u[5], -260.0);
    }
}
