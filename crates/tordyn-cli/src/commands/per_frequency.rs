//! `tordyn optimize MODEL --per-frequency`: the map i0(f) of the scheduled strategy (the
//! current minimizing one sensor's response at each frequency, physics-notes §6), with the
//! responses at the optimum, at 0 A and at i_max; CSV, JSON and SVG.

use serde_json::json;
use tordyn_core::control::schedule::{
    evaluations_per_frequency, optimum_map, Bound, MapProblem, OptimumMap,
};
use tordyn_core::frequency_response::Path;
use tordyn_core::modal::truncation::TruncationCheck;
use tordyn_core::model::SensorKind;
use tordyn_core::Model;

use super::grid::{evaluable_hz, input_station, sensor_names, unit_suffix};
use super::optimize::OptimizeArgs;
use crate::output::plot::chart::{self, Axes, Series};
use crate::output::{self, OutputFile};
use crate::InputError;

/// The flag's name in the files.
fn bound_name(b: Bound) -> &'static str {
    match b {
        Bound::Interior => "interior",
        Bound::BelowRange => "below-range",
        Bound::AboveRange => "above-range",
    }
}

/// The response columns' names: the sensor's unit per N m of input torque.
fn response_keys(kind: &SensorKind) -> [String; 3] {
    let unit = unit_suffix(kind);
    ["opt", "0a", "imax"].map(|w| format!("response_{w}_{unit}_per_nm"))
}

pub fn run(args: &OptimizeArgs, model: &Model) -> anyhow::Result<()> {
    let f_grid = super::band::grid_or_default(
        args.f,
        model,
        "optimize --per-frequency",
        super::band::GridUse::Sweep,
    )?;
    f_grid.check_frequency("--f")?;
    let sensors = sensor_names(model, &args.sensor)?;
    if sensors.len() != 1 {
        return Err(InputError(format!(
            "--per-frequency minimizes one sensor's response; --sensor names {}",
            sensors.len()
        ))
        .into());
    }
    let sensor_name = sensors[0].clone();
    let kind = model.sensor(&sensor_name).expect("checked").kind;
    let frequency_hz: Vec<f64> = f_grid.values().into_iter().map(evaluable_hz).collect();
    let evaluations = frequency_hz.len() as f64
        * evaluations_per_frequency(model.dampers.len(), args.per_damper) as f64;
    tordyn_core::limits::check(
        "the per-frequency optimum's FRF evaluations",
        evaluations,
        tordyn_core::limits::MAX_FRF_POINTS as f64,
        "choose a larger step in --f",
    )
    .map_err(|e| InputError(e.to_string()))?;
    let problem = MapProblem {
        input: input_station(model, args.input.as_deref())?,
        sensor: (sensor_name.clone(), kind),
        frequency_hz: frequency_hz.clone(),
        per_damper: args.per_damper,
    };
    let ranges = tordyn_core::control::schedule::damper_ranges(model)
        .map_err(|e| InputError(e.to_string()))?;
    let (response, truncation) = match args.structure.path() {
        Path::Modal => {
            // The grid, and each damper's range ends and 11 values between them.
            let (lo, hi) = ranges.iter().fold((f64::INFINITY, 0.0f64), |(a, b), r| {
                (
                    a.min(r.d_zero_current_nms_per_rad.max(1e-3)),
                    b.max(r.d_max_current_nms_per_rad),
                )
            });
            let d: Vec<f64> = (0..13)
                .map(|k| (lo.ln() + (hi / lo).ln() * k as f64 / 12.0).exp())
                .collect();
            let mut check = TruncationCheck::every_sensor(model, problem.input, frequency_hz, &d);
            check.damper_settings.push(
                ranges
                    .iter()
                    .map(|r| r.d_zero_current_nms_per_rad)
                    .collect(),
            );
            let (r, t) = super::structure::modal_frf_evaluator(model, &check, args.motors)?;
            (r, Some(t))
        }
        path => (
            super::structure::frf_evaluator(model, path, f_grid.end, args.motors)?,
            None,
        ),
    };
    let map = optimum_map(model, response.as_ref(), &problem)
        .map_err(|e| anyhow::anyhow!("per-frequency optimum failed: {e}"))?;
    let keys = response_keys(&kind);
    let names: Vec<&str> = model.dampers.iter().map(|d| d.name.as_str()).collect();
    let result = map_json(args, model, &map, &keys, &names, problem.input, &truncation);
    let json = serde_json::to_string_pretty(&result)?;
    if let Some(dir) = &args.out {
        let files = vec![
            OutputFile::new("optimize_per_frequency.json", json.clone()),
            OutputFile::new(
                "optimize_per_frequency.csv",
                map_csv(&map, &keys, &names, args.per_damper)?,
            ),
            OutputFile::new(
                "optimize_per_frequency.svg",
                map_svg(
                    model,
                    &map,
                    &sensor_name,
                    &kind,
                    problem.input,
                    args.per_damper,
                )?,
            ),
        ];
        output::write_all(dir, &files)?;
    }
    if args.json {
        println!("{json}");
        return Ok(());
    }
    print_summary(args, model, &map, &sensor_name, problem.input);
    if let Some(t) = &truncation {
        println!("{}", super::frf::truncation_line(t));
    }
    if let Some(dir) = &args.out {
        println!(
            "wrote optimize_per_frequency.csv, .json, .svg to {}",
            dir.display()
        );
    }
    Ok(())
}

/// One value for a common setting, one per damper otherwise (as `optimize` writes d0).
fn per_damper_value<T: serde::Serialize + Clone>(
    values: &[T],
    per_damper: bool,
) -> serde_json::Value {
    if per_damper {
        json!(values)
    } else {
        json!(values[0].clone())
    }
}

fn map_json(
    args: &OptimizeArgs,
    model: &Model,
    map: &OptimumMap,
    keys: &[String; 3],
    names: &[&str],
    input: usize,
    truncation: &Option<tordyn_core::modal::truncation::Truncation>,
) -> serde_json::Value {
    let pd = args.per_damper;
    let points: Vec<serde_json::Value> = map
        .points
        .iter()
        .map(|q| {
            let bounds: Vec<&str> = q.bound.iter().map(|&b| bound_name(b)).collect();
            let mut o = json!({
                "frequency_hz": q.frequency_hz,
                "d_opt_nms_per_rad": per_damper_value(&q.d_opt_nms_per_rad, pd),
                "current_a": per_damper_value(&q.current_a, pd),
                "current_extrapolated": q.current_extrapolated.iter().any(|&e| e),
                "bound": per_damper_value(&bounds, pd),
            });
            for (k, v) in keys.iter().zip([
                q.response_opt,
                q.response_zero_current,
                q.response_max_current,
            ]) {
                o[k.as_str()] = json!(v);
            }
            o
        })
        .collect();
    let ranges: Vec<serde_json::Value> = names
        .iter()
        .zip(&map.ranges)
        .map(|(n, r)| {
            json!({
                "damper": n,
                "d_zero_current_nms_per_rad": r.d_zero_current_nms_per_rad,
                "max_current_a": r.max_current_a,
                "d_max_current_nms_per_rad": r.d_max_current_nms_per_rad,
            })
        })
        .collect();
    json!({
        "model": model.name,
        "structural_model": args.structure.path().as_str(),
        "motors": args.motors,
        "input": model.stations[input].name,
        "sensor": map.sensor,
        "per_damper": pd,
        "dampers": names,
        "ranges": ranges,
        "interpolation": "current_a linear in frequency between the points, the end values held outside",
        "points": points,
        "modal_truncation": truncation,
    })
}

fn map_csv(
    map: &OptimumMap,
    keys: &[String; 3],
    names: &[&str],
    per_damper: bool,
) -> anyhow::Result<String> {
    let columns = if per_damper { names.len() } else { 1 };
    output::csv_string(|w| {
        let mut header = vec!["frequency_hz".to_string()];
        for n in &names[..columns] {
            let tail = if per_damper {
                format!("_{n}")
            } else {
                String::new()
            };
            for c in [
                "d_opt_nms_per_rad",
                "current_a",
                "bound",
                "current_extrapolated",
            ] {
                header.push(format!("{c}{tail}"));
            }
        }
        header.extend(keys.iter().cloned());
        w.write_record(&header)?;
        let mut fields = output::Fields::default();
        for q in &map.points {
            fields.plain(w, q.frequency_hz)?;
            for j in 0..columns {
                fields.number(w, q.d_opt_nms_per_rad[j])?;
                fields.number(w, q.current_a[j])?;
                w.write_field(bound_name(q.bound[j]))?;
                let extrapolated = if per_damper {
                    q.current_extrapolated[j]
                } else {
                    q.current_extrapolated.iter().any(|&e| e)
                };
                w.write_field(extrapolated.to_string())?;
            }
            for v in [
                q.response_opt,
                q.response_zero_current,
                q.response_max_current,
            ] {
                fields.number(w, v)?;
            }
            fields.end(w)?;
        }
        Ok(())
    })
}

fn map_svg(
    model: &Model,
    map: &OptimumMap,
    sensor: &str,
    kind: &SensorKind,
    input: usize,
    per_damper: bool,
) -> anyhow::Result<String> {
    let line = |pick: &dyn Fn(&tordyn_core::control::schedule::MapPoint) -> f64| {
        map.points
            .iter()
            .map(|q| (q.frequency_hz, pick(q)))
            .collect::<Vec<_>>()
    };
    let mut currents: Vec<Series> = if per_damper {
        model
            .dampers
            .iter()
            .enumerate()
            .map(|(j, d)| Series::line(format!("i0(f), {}", d.name), line(&|q| q.current_a[j])))
            .collect()
    } else {
        vec![Series::line(
            "i0(f), every damper",
            line(&|q| q.current_a[0]),
        )]
    };
    let (f0, f1) = (
        map.points[0].frequency_hz,
        map.points[map.points.len() - 1].frequency_hz,
    );
    let i_max = map
        .ranges
        .iter()
        .map(|r| r.max_current_a)
        .fold(0.0, f64::max);
    currents.push(Series {
        label: format!("admissible range 0 to {i_max} A"),
        points: vec![(f0, i_max), (f1, i_max)],
        dashed: true,
        markers: false,
        color: Some(7),
    });
    let unit = match kind {
        SensorKind::Torque { .. } => "N m / N m",
        SensorKind::Angle { .. } => "rad / N m",
        SensorKind::Speed { .. } => "rad/s / N m",
    };
    let responses = vec![
        Series::line(
            "at the per-frequency optimum i0(f)",
            line(&|q| q.response_opt),
        ),
        Series {
            dashed: true,
            ..Series::line("at 0 A (passive)", line(&|q| q.response_zero_current))
        },
        Series {
            dashed: true,
            ..Series::line(
                format!("at i_max = {i_max} A"),
                line(&|q| q.response_max_current),
            )
        },
    ];
    let mut response_axes = Axes::new(
        "",
        "Excitation frequency [Hz]",
        format!(
            "|{sensor} / torque at {}| [{unit}]",
            model.stations[input].name
        ),
    );
    response_axes.y_log = true;
    chart::svg(
        (1000, 820),
        1,
        &[
            (
                Axes::new(
                    format!(
                        "{}: per-frequency optimum current (minimum |FRF| of {sensor} at each f)",
                        model.name
                    ),
                    "Excitation frequency [Hz]",
                    "Optimal coil current i0 [A]",
                ),
                currents,
            ),
            (response_axes, responses),
        ],
    )
}

fn print_summary(args: &OptimizeArgs, model: &Model, map: &OptimumMap, sensor: &str, input: usize) {
    let n = map.points.len();
    let count = |b: Bound| map.points.iter().filter(|q| q.bound[0] == b).count();
    println!(
        "{} - per-frequency optimum i0(f) ({} model, {} frequencies from {} to {} Hz, {sensor} for \
         a torque at {})",
        model.name,
        args.structure.path().as_str(),
        n,
        map.points[0].frequency_hz,
        map.points[n - 1].frequency_hz,
        model.stations[input].name
    );
    for (d, r) in model.dampers.iter().zip(&map.ranges) {
        println!(
            "  {}: d from {:.4} (0 A) to {:.4} N m s/rad ({} A)",
            d.name, r.d_zero_current_nms_per_rad, r.d_max_current_nms_per_rad, r.max_current_a
        );
    }
    println!(
        "  first damper: optimum inside the range at {} frequencies, clipped to 0 A at {}, to i_max at {}",
        count(Bound::Interior),
        count(Bound::BelowRange),
        count(Bound::AboveRange)
    );
    if let Some(peak) = map
        .points
        .iter()
        .max_by(|a, b| a.response_zero_current.total_cmp(&b.response_zero_current))
    {
        println!(
            "  at the largest 0 A response ({:.2} Hz): |H| {:.4} at 0 A -> {:.4} at i0 = {} A ({:.2}x)",
            peak.frequency_hz,
            peak.response_zero_current,
            peak.response_opt,
            peak.current_a
                .iter()
                .map(|i| format!("{i:.4}"))
                .collect::<Vec<_>>()
                .join(", "),
            peak.response_zero_current / peak.response_opt
        );
    }
}
