//! `tordyn optimize MODEL`: the open-loop optimum of eq. (5.1), the current that realizes it,
//! and the root locus from free to locked rings; with `--per-frequency` the map i0(f) of the
//! scheduled strategy instead ([`super::per_frequency`]).

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use serde_json::json;
use tordyn_core::control::open_loop::{
    check_worst_case, compare_with_passive, optimize, scan_grid, worst_case, Improvement,
    OptimumProblem, OPTIMUM_TOLERANCE,
};
use tordyn_core::control::root_locus::root_locus;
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
    /// the model's band, from its modes, step 0.5 Hz, coarser beyond 600 points; see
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
    for (damper, d) in model.dampers.iter().zip(d0) {
        println!("  {}: d0 = {d:.4} N m s/rad", damper.name);
    }
    for c in &currents {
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
    println!(
        "  worst case at d0: {:.4} at {:.2} Hz ({})",
        opt.worst_case.max_frf, opt.worst_case.peak_frequency_hz, opt.worst_case.sensor
    );
    match reduction {
        Some(r) => println!(
            "  passive (0 A, d = {:?}): {:.4} at {:.2} Hz; reduction {r:.2}x",
            passive_d, passive.max_frf, passive.peak_frequency_hz
        ),
        None => println!(
            "  passive (0 A, d = {:?}): {:.4} at {:.2} Hz; no improvement over passive: the \
             dampers cannot lower the worst case by more than the optimizer tolerance ({:.0e} \
             relative), so d0 above is no better than 0 A",
            passive_d, passive.max_frf, passive.peak_frequency_hz, OPTIMUM_TOLERANCE
        ),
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
    let band = match args.band {
        Some(b) => b,
        None => {
            let [f0, f1] = band::default_band_hz(&band::of_model(model, "optimize")?);
            (f0, f1)
        }
    };
    let problem = OptimumProblem {
        input: input_station(model, args.input.as_deref())?,
        sensors: sensors
            .iter()
            .map(|n| (n.clone(), model.sensor(n).expect("checked").kind))
            .collect(),
        band_hz: (band.0.max(1e-3), band.1),
        scan_step_hz: ((band.1 - band.0) / 1500.0).max(1e-4),
        dampers: model.dampers.len(),
        per_damper: args.per_damper,
        d_range: (1e-3, 1e3),
    };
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
    let opt = optimize(response.as_ref(), &problem).context("optimization failed")?;
    let passive = worst_case(response.as_ref(), &problem, &passive_d)?;
    if !(opt.worst_case.max_frf.is_finite() && passive.max_frf.is_finite()) {
        anyhow::bail!("the worst-case response is not finite: numerical failure, nothing written");
    }
    // Each worst case carries its own check before it is compared or written.
    for (what, d, w) in [
        (
            "the optimum",
            &opt.optimal_damping_nms_per_rad,
            &opt.worst_case,
        ),
        ("the passive setting", &passive_d, &passive),
    ] {
        if let Some(defect) =
            check_worst_case(response.as_ref(), &problem, d, w, OPTIMUM_TOLERANCE)?
        {
            anyhow::bail!(
                "numerical failure at {what} (d = {d:?} N m s/rad): {defect}; nothing written"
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
            "numerical failure: the optimum's worst case {:.6e} at d = {:?} N m s/rad is {ratio:.4}x \
             the passive {:.6e} at d = {passive_d:?} (inside the search range, so the search or \
             the frequency response is not reliable on this model); nothing written",
            opt.worst_case.max_frf,
            opt.optimal_damping_nms_per_rad,
            passive.max_frf
        );
    }
    let reduction = match verdict {
        Improvement::Reduced { reduction } => Some(reduction),
        _ => None,
    };
    let currents: Vec<serde_json::Value> = model
        .dampers
        .iter()
        .zip(&opt.optimal_damping_nms_per_rad)
        .map(|(damper, &d)| match Characteristic::new(&model.characteristics[damper.characteristic]).current_for_damping(d) {
            Ok(i) => json!({ "damper": damper.name, "current_a": i.value, "extrapolated": i.extrapolated }),
            Err(e) => json!({ "damper": damper.name, "current_a": null, "reason": e.to_string() }),
        })
        .collect();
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
        "peak_sensor": opt.worst_case.sensor,
        "current_a": if args.per_damper { json!(currents.iter().map(|c| c["current_a"].clone()).collect::<Vec<_>>()) } else { first["current_a"].clone() },
        "current_extrapolated": currents.iter().any(|c| c["extrapolated"] == true),
        "reason": currents.iter().find_map(|c| c.get("reason").cloned()),
        "currents": currents,
        "passive_damping_nms_per_rad": passive_d,
        "passive_max_frf": passive.max_frf,
        "passive_peak_frequency_hz": passive.peak_frequency_hz,
        "improvement": reduction.is_some(),
        "reduction": reduction,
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
    let currents = run
        .currents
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
