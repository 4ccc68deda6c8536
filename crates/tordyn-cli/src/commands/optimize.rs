//! `tordyn optimize MODEL`: the open-loop optimum of eq. (5.1), the current that realizes it,
//! and the root locus from free to locked rings; with `--per-frequency` the map i0(f) of the
//! scheduled strategy instead ([`super::per_frequency`]).

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use serde_json::json;
use tordyn_core::control::open_loop::{
    check_worst_case, compare_with_passive, design_optimum, scan_grid, worst_case, Improvement,
    OptimumProblem, OPTIMUM_TOLERANCE,
};
use tordyn_core::control::root_locus::root_locus;
use tordyn_core::damper::common_damping_range_nms_per_rad;
use tordyn_core::damper::Characteristic;
use tordyn_core::frequency_response::Path;
use tordyn_core::modal::reduced::ModalModel;
use tordyn_core::modal::truncation::TruncationCheck;

use super::band;
use super::frf::{damping_at, FrfModel};
use super::grid::{input_station, parse_band, sensor_names, Range};
use super::load_model;
use crate::output::{self, OutputFile};
use crate::InputError;
use tordyn_core::limits::readable as number;

/// Numbers for a message, comma-separated ([`number`] each).
fn numbers(values: &[f64]) -> String {
    values
        .iter()
        .map(|&v| number(v))
        .collect::<Vec<_>>()
        .join(", ")
}

#[derive(Args)]
pub struct OptimizeArgs {
    /// Model file (TOML).
    pub model: PathBuf,
    /// Structural model (the hybrid model by default, as in every command).
    #[arg(long = "model", value_enum, default_value_t = FrfModel::Hybrid)]
    pub structure: FrfModel,
    /// Frequency band A:B of the worst case, Hz [default: the model's band, from its modes; see
    /// docs/tutorial.md, "Frequency band"].
    #[arg(long, value_name = "A:B", value_parser = parse_band, conflicts_with = "per_frequency")]
    pub band: Option<(f64, f64)>,
    /// Instead of eq. (5.1): at each frequency of --f, the current minimizing the response of
    /// one sensor there (the scheduled strategy's map i0(f)); --out writes
    /// optimize_per_frequency.{csv,json,svg}.
    #[arg(long)]
    pub per_frequency: bool,
    /// Frequency grid A:B:STEP of --per-frequency, Hz (0 Hz is evaluated at 1 mHz) [default:
    /// the model's band, from its modes, on its grid step (0.5 Hz for a first mode of 50-100 Hz), coarser beyond 600 points; see
    /// docs/tutorial.md, "Frequency band"].
    #[arg(long = "f", value_name = "A:B:STEP", requires = "per_frequency")]
    pub f: Option<Range>,
    /// Sensors whose worst case is minimized together, comma list (default: the first torque
    /// sensor, else the first sensor).
    #[arg(long, value_delimiter = ',')]
    pub sensor: Vec<String>,
    /// Excitation station (default: the station of the first load, else the last station).
    #[arg(long)]
    pub input: Option<String>,
    /// Include the asynchronous motor's linearized electro-magnetic impedance at its operating
    /// point (default: an ideal drive, the paper's FRF).
    #[arg(long)]
    pub motors: bool,
    /// One coefficient per damper instead of a common one.
    #[arg(long)]
    pub per_damper: bool,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
    /// Write optimum.json and root_locus.{csv,svg} into DIR (with --per-frequency:
    /// optimize_per_frequency.{csv,json,svg}).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

pub fn run(args: &OptimizeArgs) -> anyhow::Result<()> {
    let model = load_model(&args.model)?;
    if model.dampers.is_empty() {
        return Err(InputError(format!(
            "{} has no [[damper]]: nothing to optimize",
            args.model.display()
        ))
        .into());
    }
    if args.per_frequency {
        return super::per_frequency::run(args, &model);
    }
    let OptimumRun {
        problem,
        sensors,
        currents,
        d0,
        result,
        opt,
        passive,
        passive_d,
        reduction,
        truncation,
    } = compute(args, &model)?;
    let d0 = &d0;
    let band = (problem.band_hz.0, problem.band_hz.1);
    let json = serde_json::to_string_pretty(&result)?;
    if let Some(dir) = &args.out {
        let modal = ModalModel::for_band(&model, band.1, 1.5, 12)?;
        // 40 points a decade: the damping ratio's peak is round, not a corner.
        let grid: Vec<f64> = (0..=280)
            .map(|k| 10f64.powf(-3.0 + 7.0 * k as f64 / 280.0))
            .collect();
        let locus = root_locus(&modal, &grid, 3);
        let csv = output::csv_string(|w| {
            let mut header = vec!["d_nms_per_rad".to_string()];
            for b in 1..=locus.branches.len() {
                header.push(format!("mode_{b}_frequency_hz"));
                header.push(format!("mode_{b}_damping_ratio"));
            }
            w.write_record(&header)?;
            for (k, d) in locus.d_nms_per_rad.iter().enumerate() {
                let mut row = vec![format!("{d:.6e}")];
                for b in &locus.branches {
                    row.push(format!("{:.9e}", b.frequency_hz[k]));
                    row.push(format!("{:.9e}", b.damping_ratio[k]));
                }
                w.write_record(&row)?;
            }
            Ok(())
        })?;
        let dampers = match model.dampers.as_slice() {
            [one] => format!("damper {}", one.name),
            [_, _] => "both dampers alike".to_string(),
            all => format!("all {} dampers alike", all.len()),
        };
        let files = vec![
            OutputFile::new("optimum.json", json.clone()),
            OutputFile::new("root_locus.csv", csv),
            OutputFile::new(
                "root_locus.svg",
                crate::output::plot::locus::root_locus_svg(
                    &model.name,
                    &locus,
                    d0[0],
                    band.1,
                    &dampers,
                )?,
            ),
        ];
        output::write_all(dir, &files)?;
    }
    if args.json {
        println!("{json}");
        return Ok(());
    }
    println!(
        "{} - open-loop optimum, eq. (5.1) ({} model, {} to {} Hz, sensors {})",
        model.name,
        args.structure.path().as_str(),
        problem.band_hz.0,
        problem.band_hz.1,
        sensors.join(", ")
    );
    let realizable = result["realizable"] == true;
    let range_note = match result["realizable_damping_nms_per_rad"].as_array() {
        Some(r) if !realizable => format!(
            " (unrealizable: the characteristics realize {} to {} N m s/rad)",
            number(r[0].as_f64().unwrap_or(f64::NAN)),
            number(r[1].as_f64().unwrap_or(f64::NAN))
        ),
        _ => String::new(),
    };
    for (damper, d) in model.dampers.iter().zip(d0) {
        println!(
            "  {}: d0 = {} N m s/rad{range_note}",
            damper.name,
            number(*d)
        );
    }
    print_currents(&currents);
    println!(
        "  worst case at d0: {} at {:.2} Hz ({})",
        number(opt.worst_case.max_frf),
        opt.worst_case.peak_frequency_hz,
        opt.worst_case.sensor
    );
    let passive_line = if passive.unbounded {
        format!(
            "  passive (0 A, d = {}): unbounded (an undamped mode at {:.2} Hz)",
            numbers(&passive_d),
            passive.peak_frequency_hz
        )
    } else {
        format!(
            "  passive (0 A, d = {}): {} at {:.2} Hz",
            numbers(&passive_d),
            number(passive.max_frf),
            passive.peak_frequency_hz
        )
    };
    match reduction {
        Some(r) if r.is_finite() => println!("{passive_line}; reduction {r:.2}x"),
        Some(_) => println!("{passive_line}; the optimum bounds it"),
        None => println!(
            "{passive_line}; no improvement over passive: the dampers cannot lower the worst \
             case by more than the optimizer tolerance ({:.0e} relative), so d0 above is no \
             better than 0 A",
            OPTIMUM_TOLERANCE
        ),
    }
    let best = &result["best_realizable"];
    if best.is_object() {
        let d = best["damping_nms_per_rad"].clone();
        let d = d
            .as_f64()
            .map(|v| vec![v])
            .or_else(|| {
                d.as_array()
                    .map(|a| a.iter().filter_map(|v| v.as_f64()).collect())
            })
            .unwrap_or_default();
        println!(
            "  best realizable: d = {} N m s/rad, worst case {} at {:.2} Hz{}",
            numbers(&d),
            number(best["min_max_frf"].as_f64().unwrap_or(f64::NAN)),
            best["peak_frequency_hz"].as_f64().unwrap_or(f64::NAN),
            match best["reduction"].as_f64() {
                Some(r) => format!("; reduction {r:.2}x"),
                None => String::new(),
            }
        );
        if let Some(c) = best["currents"].as_array() {
            print_currents(c);
        }
    }
    if let Some(t) = &truncation {
        println!("{}", super::frf::truncation_line(t));
    }
    if let Some(dir) = &args.out {
        println!(
            "wrote optimum.json, root_locus.csv, root_locus.svg to {}",
            dir.display()
        );
    }
    Ok(())
}

/// One line per damper: the current realizing its coefficient, or why none does.
fn print_currents(currents: &[serde_json::Value]) {
    for c in currents {
        match c["current_a"].as_f64() {
            Some(i) => println!(
                "  {}: i0 = {i:.3} A{}",
                c["damper"].as_str().unwrap_or(""),
                if c["extrapolated"] == true {
                    " (extrapolated beyond the table)"
                } else {
                    ""
                }
            ),
            None => println!(
                "  {}: no current realizes d0: {}",
                c["damper"].as_str().unwrap_or(""),
                c["reason"].as_str().unwrap_or("")
            ),
        }
    }
}

/// What [`compute`] found: the problem solved, its sensors, the current per damper (JSON
/// objects of optimum.json's `currents`), the optimal d0 per damper and optimum.json itself.
pub struct OptimumRun {
    pub problem: OptimumProblem,
    pub sensors: Vec<String>,
    pub currents: Vec<serde_json::Value>,
    pub d0: Vec<f64>,
    pub result: serde_json::Value,
    pub opt: tordyn_core::control::open_loop::Optimum,
    pub passive: tordyn_core::control::open_loop::WorstCase,
    /// The passive coefficients (0 A), N m s/rad.
    pub passive_d: Vec<f64>,
    /// passive / optimum worst case, when the optimum is better.
    pub reduction: Option<f64>,
    pub truncation: Option<tordyn_core::modal::truncation::Truncation>,
}

/// The open-loop optimum of eq. (5.1) for `args` (without --per-frequency) on `model`, checked
/// as `tordyn optimize` checks it; also `tordyn serve`'s `safe_current_a = "open-loop-optimum"`.
pub fn compute(args: &OptimizeArgs, model: &tordyn_core::Model) -> anyhow::Result<OptimumRun> {
    let sensors = sensor_names(model, &args.sensor)?;
    let modes = band::of_model(model, "optimize")?;
    let band = match args.band {
        Some(b) => b,
        None => {
            let [f0, f1] = band::default_band_hz(&modes);
            (f0, f1)
        }
    };
    let problem = OptimumProblem::for_model(
        model,
        &modes,
        input_station(model, args.input.as_deref())?,
        sensors
            .iter()
            .map(|n| (n.clone(), model.sensor(n).expect("checked").kind))
            .collect(),
        (band.0.max(1e-3), band.1),
        args.per_damper,
    );
    let passive_d = damping_at(model, 0.0).ok_or_else(|| {
        InputError("a characteristic does not cover 0 A: no passive reference".into())
    })?;
    let (response, truncation) = match args.structure.path() {
        Path::Modal => {
            // The worst case's scan grid, every damper over the search range, and passive.
            let grid = scan_grid(&problem, false);
            let (lo, hi) = (problem.d_range.0.ln(), problem.d_range.1.ln());
            let d: Vec<f64> = (0..13)
                .map(|k| (lo + (hi - lo) * k as f64 / 12.0).exp())
                .collect();
            let mut check = TruncationCheck::every_sensor(model, problem.input, grid, &d);
            check.damper_settings.push(passive_d.clone());
            let (r, t) = super::structure::modal_frf_evaluator(model, &check, args.motors)?;
            (r, Some(t))
        }
        path => (
            super::structure::frf_evaluator(model, path, band.1, args.motors)?,
            None,
        ),
    };
    let design = design_optimum(
        response.as_ref(),
        &problem,
        common_damping_range_nms_per_rad(model),
    )
    .context("optimization failed")?;
    let opt = design.optimum.clone();
    let passive = worst_case(response.as_ref(), &problem, &passive_d)?;
    // An unbounded worst case is an undamped mode (an answer); NaN or an infinite optimum is
    // not: the dampers damp every mode they reach at any d > 0.
    if opt.worst_case.unbounded || !opt.worst_case.max_frf.is_finite() || passive.max_frf.is_nan() {
        anyhow::bail!(
            "the worst-case response at the optimum is not finite{}: numerical failure, nothing written",
            if opt.worst_case.unbounded {
                format!(
                    " (a mode at {} Hz is undamped at every damper coefficient: the dampers \
                     cannot reach it)",
                    number(opt.worst_case.peak_frequency_hz)
                )
            } else {
                String::new()
            }
        );
    }
    // Each worst case carries its own check before it is compared or written.
    let mut checked = vec![
        (
            "the optimum",
            &opt.optimal_damping_nms_per_rad,
            &opt.worst_case,
        ),
        ("the passive setting", &passive_d, &passive),
    ];
    if let Some(best) = &design.best_realizable {
        checked.push((
            "the best realizable setting",
            &best.optimal_damping_nms_per_rad,
            &best.worst_case,
        ));
    }
    for (what, d, w) in checked {
        if let Some(defect) =
            check_worst_case(response.as_ref(), &problem, d, w, OPTIMUM_TOLERANCE)?
        {
            anyhow::bail!(
                "numerical failure at {what} (d = {} N m s/rad): {defect}; nothing written",
                numbers(d)
            );
        }
    }
    let verdict = compare_with_passive(
        &opt.worst_case,
        &passive,
        &passive_d,
        &problem,
        OPTIMUM_TOLERANCE,
    );
    if let Improvement::Worse { ratio } = verdict {
        anyhow::bail!(
            "numerical failure: the optimum's worst case {:.6e} at d = {} N m s/rad is {ratio:.4}x \
             the passive {:.6e} at d = {} (inside the search range, so the search or \
             the frequency response is not reliable on this model); nothing written",
            opt.worst_case.max_frf,
            numbers(&opt.optimal_damping_nms_per_rad),
            passive.max_frf,
            numbers(&passive_d)
        );
    }
    let reduction = match verdict {
        Improvement::Reduced { reduction } => Some(reduction),
        _ => None,
    };
    let currents_for = |d: &[f64]| -> Vec<serde_json::Value> {
        model
            .dampers
            .iter()
            .zip(d)
            .map(|(damper, &d)| match Characteristic::new(&model.characteristics[damper.characteristic]).current_for_damping(d) {
                Ok(i) => json!({ "damper": damper.name, "current_a": i.value, "extrapolated": i.extrapolated }),
                Err(e) => json!({ "damper": damper.name, "current_a": null, "reason": e.to_string() }),
            })
            .collect()
    };
    let currents = currents_for(&opt.optimal_damping_nms_per_rad);
    let best_realizable = design.best_realizable.as_ref().map(|best| {
        let currents = currents_for(&best.optimal_damping_nms_per_rad);
        let reduction = passive.max_frf / best.worst_case.max_frf;
        json!({
            "damping_nms_per_rad": if args.per_damper { json!(&best.optimal_damping_nms_per_rad) } else { json!(best.optimal_damping_nms_per_rad[0]) },
            "current_a": if args.per_damper { json!(currents.iter().map(|c| c["current_a"].clone()).collect::<Vec<_>>()) } else { currents[0]["current_a"].clone() },
            "currents": currents,
            "min_max_frf": best.worst_case.max_frf,
            "peak_frequency_hz": best.worst_case.peak_frequency_hz,
            "peak_sensor": best.worst_case.sensor,
            "reduction": reduction.is_finite().then_some(reduction),
        })
    });
    let first = &currents[0];
    let d0 = opt.optimal_damping_nms_per_rad.clone();
    let result = json!({
        "model": model.name,
        "structural_model": args.structure.path().as_str(),
        "motors": args.motors,
        "band_hz": [problem.band_hz.0, problem.band_hz.1],
        "input": model.stations[problem.input].name,
        "sensors": sensors,
        "optimal_damping_nms_per_rad": if args.per_damper { json!(&d0) } else { json!(d0[0]) },
        "min_max_frf": opt.worst_case.max_frf,
        "peak_frequency_hz": opt.worst_case.peak_frequency_hz,
        "realizable": design.realizable,
        "realizable_damping_nms_per_rad": design.realizable_range_nms_per_rad.map(|(a, b)| [a, b]),
        "best_realizable": best_realizable,
        "search_range_nms_per_rad": [problem.d_range.0, problem.d_range.1],
        "peak_sensor": opt.worst_case.sensor,
        "current_a": if args.per_damper { json!(currents.iter().map(|c| c["current_a"].clone()).collect::<Vec<_>>()) } else { first["current_a"].clone() },
        "current_extrapolated": currents.iter().any(|c| c["extrapolated"] == true),
        "reason": currents.iter().find_map(|c| c.get("reason").cloned()),
        "currents": currents,
        "passive_damping_nms_per_rad": passive_d,
        "passive_max_frf": passive.max_frf,
        "passive_unbounded": passive.unbounded,
        "passive_peak_frequency_hz": passive.peak_frequency_hz,
        "improvement": reduction.is_some(),
        // null also where the passive worst case is unbounded (passive_unbounded).
        "reduction": reduction.filter(|r| r.is_finite()),
        "optimizer_tolerance": OPTIMUM_TOLERANCE,
        "modal_truncation": truncation,
        "evaluations": opt.evaluations,
    });
    Ok(OptimumRun {
        problem,
        sensors,
        currents,
        d0,
        result,
        opt,
        passive,
        passive_d,
        reduction,
        truncation,
    })
}

/// The per-damper currents of the open-loop optimum `tordyn optimize MODEL` reports with its
/// defaults, for `model` read from `path`, A; an error names a damper whose current is not
/// available (the optimal coefficient outside its characteristic).
pub fn default_optimum_currents(
    path: &std::path::Path,
    model: &tordyn_core::Model,
) -> anyhow::Result<(Vec<f64>, serde_json::Value)> {
    #[derive(clap::Parser)]
    struct Defaults {
        #[command(flatten)]
        args: OptimizeArgs,
    }
    use clap::Parser as _;
    if model.dampers.is_empty() {
        anyhow::bail!("the model has no [[damper]]: there is no open-loop optimum");
    }
    // `--`: a model path that begins with '-' is still the path, not an option.
    let d = Defaults::try_parse_from([
        std::ffi::OsStr::new("optimize"),
        std::ffi::OsStr::new("--"),
        path.as_os_str(),
    ])?;
    let run = compute(&d.args, model)?;
    // An optimum beyond the characteristics: the best current any setting realizes.
    let currents = match run.result["best_realizable"]["currents"].as_array() {
        Some(best) if run.result["realizable"] == false => best.clone(),
        _ => run.currents.clone(),
    };
    let currents = currents
        .iter()
        .map(|c| {
            c["current_a"].as_f64().ok_or_else(|| {
                anyhow::anyhow!(
                    "the open-loop optimum has no current for damper {}: {}",
                    c["damper"].as_str().unwrap_or("?"),
                    c["reason"].as_str().unwrap_or("no reason given")
                )
            })
        })
        .collect::<anyhow::Result<Vec<f64>>>()?;
    Ok((currents, run.result))
}
