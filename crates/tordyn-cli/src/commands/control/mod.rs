//! `tordyn control MODEL --control FILE --out DIR`: every strategy of the control file in
//! every scenario through the sampled-data loop (issue 13 item 4; docs/control-file.md), in
//! parallel over the runs; metrics per run and sensor, time histories, the comparison, and
//! with `--ring-inertia` the same comparison for scaled ring inertias.

mod figures;
mod files;
pub(crate) mod runs;

use std::path::PathBuf;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use tordyn_core::control::file::{CaseSteps, ControlFile};
use tordyn_core::control::scenario::{self, StructuralChoice};
use tordyn_core::limits::{self, readable};
use tordyn_core::Model;

use super::load_model;
use super::structure::{build, TimeModel};
use crate::InputError;
use runs::{Case, Done, Failure, Row};

#[derive(Args)]
pub struct ControlArgs {
    /// Model file (TOML).
    pub model: PathBuf,
    /// Control file (TOML, docs/control-file.md): loop, strategies, scenarios, faults, metrics.
    #[arg(long, value_name = "FILE")]
    pub control: PathBuf,
    /// Output directory.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Print the metrics as JSON to stdout (an object with a `runs` array).
    #[arg(long)]
    pub json: bool,
    /// Check the control file against the model (every scenario set up, the work bounded) and
    /// stop before any run, writing nothing: what the study does before its first step.
    #[arg(long, hide = true)]
    pub check_only: bool,
    /// Repeat the comparison with every ring inertia scaled by each factor (e.g. 0.5,1,2,4).
    #[arg(long, value_delimiter = ',', value_parser = super::values::inertia_factor)]
    pub ring_inertia: Vec<f64>,
    /// Structural model of every scenario (default: each scenario's `model`, else modal).
    #[arg(long = "model", value_enum)]
    pub structure: Option<TimeModel>,
    /// With --controller: the strategy runs in that `tordyn serve` (one run per scenario, in
    /// turn, named `remote`; the file's strategies are not run) and controller.json reports
    /// each run's link.
    #[command(flatten)]
    pub remote: super::remote::RemoteArgs,
}

/// Read and check the control file (errors with file, line and column: exit 2).
pub(crate) fn load_control(path: &std::path::Path) -> anyhow::Result<ControlFile> {
    let bytes = std::fs::read(path)
        .map_err(|e| InputError(format!("cannot read control file {}: {e}", path.display())))?;
    Ok(tordyn_core::control::file::parse_control_bytes(
        &bytes,
        &path.display().to_string(),
    )?)
}

/// The metrics sensors (model indices) and the reference sensor's index among them
/// ([`tordyn_core::control::runs::metric_sensors`]; an unknown sensor is an input error).
pub(crate) fn metric_sensors(
    model: &Model,
    control: &ControlFile,
) -> anyhow::Result<(Vec<usize>, usize)> {
    tordyn_core::control::runs::metric_sensors(model, control).map_err(|e| InputError(e).into())
}

pub fn run(args: &ControlArgs) -> anyhow::Result<()> {
    let (failed, runs) = run_reporting(args)?;
    if !failed.is_empty() {
        for f in &failed {
            eprintln!("failed: {f}");
        }
        anyhow::bail!(
            "{} of {runs} runs failed numerically (reported in control_runs.json, left out of the results)",
            failed.len(),
        );
    }
    Ok(())
}

/// [`run`], returning the runs that failed numerically (reported in control_runs.json, the
/// others written) and the number of runs instead of failing: the study goes on past a failed
/// strategy.
pub(crate) fn run_reporting(args: &ControlArgs) -> anyhow::Result<(Vec<String>, usize)> {
    let base = load_model(&args.model)?;
    let control = load_control(&args.control)?;
    let base = control.model_with_sensors(&base).map_err(InputError)?;
    let (sensors, reference) = metric_sensors(&base, &control)?;
    let study = !args.ring_inertia.is_empty();
    let factors = if study {
        args.ring_inertia.clone()
    } else {
        vec![1.0]
    };
    let models: Vec<Model> = factors
        .iter()
        .map(|&f| {
            let mut m = base.clone();
            m.dampers.iter_mut().for_each(|d| d.ring_inertia_kg_m2 *= f);
            m
        })
        .collect();
    let address = args.remote.address()?;
    let remote_settings = match &address {
        Some(_) if study => {
            return Err(InputError(
                "--ring-inertia needs the strategies in process: leave out --controller".into(),
            )
            .into())
        }
        Some(_) => Some(args.remote.settings(&base)?),
        None => None,
    };
    let remote = address.as_deref().zip(remote_settings.as_ref());
    let strategies = if remote.is_some() {
        vec![tordyn_core::control::file::StrategyEntry {
            name: "remote".into(),
            kind: "remote".into(),
            params: Default::default(),
            place: control.strategies[0].place,
            key_places: Vec::new(),
        }]
    } else {
        runs::strategies_with_passive(&control)
    };
    // The cases, checked before anything runs.
    let mut cases: Vec<Case> = Vec::new();
    let mut total_steps = 0.0;
    // Steps x structural degrees of freedom of all runs, and the most samples one run records.
    let mut total_work = 0.0;
    let mut most_recorded: f64 = 0.0;
    for (model, &factor) in models.iter().zip(&factors) {
        let loop_settings = control.loop_for(model);
        let top_hz = super::band::time_domain_top_hz(model, "control")?;
        let mut case_steps = Vec::with_capacity(control.scenarios.len());
        for entry in &control.scenarios {
            let sc = &entry.scenario;
            let at = control.at(entry.place);
            let kind = args.structure.unwrap_or(match sc.structure {
                Some(StructuralChoice::Fem) => TimeModel::Fem,
                _ => TimeModel::Modal,
            });
            let structure = build(model, kind, top_hz, 12)?;
            let drive =
                scenario::resolve_drive(model, sc).map_err(|e| InputError(format!("{at}: {e}")))?;
            let setup = scenario::setup(
                model,
                structure.as_ref(),
                sc,
                drive,
                &model.sensors[sensors[reference]].kind,
            )
            .map_err(|e| InputError(format!("{at}: {e}")))?;
            let (dt_s, record_every) = tordyn_core::control::runs::steps(
                sc,
                &loop_settings,
                control.metrics.record_hz,
                top_hz,
            );
            let steps = sc.duration_s / dt_s;
            case_steps.push(CaseSteps { dt_s, record_every });
            total_steps += steps * strategies.len() as f64;
            total_work += steps * strategies.len() as f64 * structure.dofs() as f64;
            most_recorded = most_recorded.max(steps / record_every as f64);
            cases.push(Case {
                factor,
                model,
                structure,
                scenario: sc,
                setup,
                loop_settings: loop_settings.clone(),
                dt_s,
                record_every,
            });
        }
        // Everything that needs the model, once and with its place, before any run.
        control
            .check_against(model, &case_steps)
            .map_err(InputError)?;
    }
    let plan: Vec<(usize, usize)> = (0..cases.len())
        .flat_map(|c| (0..strategies.len()).map(move |s| (c, s)))
        .collect();
    limits::check(
        &format!(
            "the time steps of all {} runs ({} strategies x {} scenarios x {} ring inertias)",
            plan.len(),
            strategies.len(),
            control.scenarios.len(),
            factors.len()
        ),
        total_steps,
        limits::MAX_TIME_STEPS as f64,
        "run fewer strategies, scenarios or ring-inertia factors, or shorten the scenarios",
    )
    .map_err(|e| InputError(e.to_string()))?;
    limits::check(
        &format!(
            "the work of all {} runs (time steps x structural degrees of freedom)",
            plan.len()
        ),
        total_work,
        limits::MAX_STEP_DOFS,
        "run fewer strategies, scenarios or ring-inertia factors, shorten the scenarios, or \
         take `--model modal` (fewer degrees of freedom)",
    )
    .and_then(|()| {
        limits::check(
            "the samples one run records",
            most_recorded,
            limits::MAX_OUTPUT_SAMPLES as f64,
            "lower [metrics] record_hz or shorten the scenarios",
        )
    })
    .map_err(|e| InputError(e.to_string()))?;
    if args.check_only {
        return Ok((Vec::new(), 0));
    }
    let bar = ProgressBar::new(plan.len() as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{msg} [{bar:40}] {pos}/{len} runs, {elapsed} elapsed, ETA {eta}",
        )
        .map_err(|e| anyhow::anyhow!("{e}"))?
        .progress_chars("=> "),
    );
    bar.set_message(format!("control ({} steps)", readable(total_steps)));
    let one = |&(c, s): &(usize, usize)| {
        let r = runs::run(c, &cases[c], &strategies[s], &control, remote);
        bar.inc(1);
        r
    };
    // One controlling client at a time: the remote runs in turn.
    let outcomes: Vec<Result<Done, Failure>> = if remote.is_some() {
        plan.iter().map(one).collect()
    } else {
        plan.par_iter().map(one).collect()
    };
    bar.finish_and_clear();
    let mut done = Vec::new();
    let mut input = Vec::new();
    let mut failed = Vec::new();
    for o in outcomes {
        match o {
            Ok(d) => done.push(d),
            Err(Failure::Input(m)) => input.push(m),
            Err(Failure::Numerical(m)) => failed.push(m),
        }
    }
    if !input.is_empty() {
        return Err(InputError(input.join("\n")).into());
    }
    let mut rows: Vec<Row> = done
        .iter()
        .flat_map(|d| runs::rows(&cases[d.case], d, &sensors, control.metrics.threshold_nm))
        .collect();
    files::relate_to_passive(&mut rows, &strategies);
    let reference_name = base.sensors[sensors[reference]].name.clone();
    let written = files::write(
        args,
        &base,
        &control,
        &cases,
        &done,
        &rows,
        &failed,
        &reference_name,
        study,
    )?;
    if remote.is_some() {
        let reports: Vec<serde_json::Value> = done
            .iter()
            .map(|d| serde_json::json!({ "scenario": cases[d.case].scenario.name, "link": d.remote }))
            .collect();
        crate::output::write_all_to(
            &args.out.join("controller.json"),
            &serde_json::to_string_pretty(
                &serde_json::json!({ "controller": args.remote.controller, "runs": reports }),
            )?,
        )?;
        for d in &done {
            if let Some(r) = &d.remote {
                print!("{}: ", cases[d.case].scenario.name);
                super::remote::print_report(r);
            }
        }
    }
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&files::summary(
                &base,
                &control,
                &rows,
                &failed,
                &reference_name
            ))?
        );
    } else {
        print_table(&rows, &reference_name);
        // A direct-on-line start-up against more than the starting torque is a stall.
        if let Some(c) = tordyn_core::motor::start_capability(&base).filter(|c| !c.starts()) {
            for e in control.scenarios.iter().filter(|e| {
                matches!(
                    e.scenario.kind,
                    tordyn_core::control::scenario::ScenarioKind::StartUp
                )
            }) {
                println!(
                    "scenario `{}`: the motor does not start (starting torque {} N m below the loads' mean {} N m): its runs are a stall, not a run-up",
                    e.scenario.name,
                    readable(c.starting_torque_nm),
                    readable(c.load_torque_nm)
                );
            }
        }
        for w in files::lqr_weights(&base, &control) {
            println!(
                "{}: LQR weights E_ref = {} J, M_ref = {} N m (from {})",
                w["strategy"].as_str().unwrap_or("?"),
                readable(w["energy_scale_j"].as_f64().unwrap_or(f64::NAN)),
                readable(w["torque_scale_nm"].as_f64().unwrap_or(f64::NAN)),
                w["from"].as_str().unwrap_or("?")
            );
        }
        println!("wrote {} to {}", written.join(", "), args.out.display());
    }
    Ok((failed, plan.len()))
}

/// The reference sensor's rows as a short table.
fn print_table(rows: &[Row], reference: &str) {
    println!(
        "{:<10} {:<18} {:<18} {:>10} {:>10} {:>10} {:>9}",
        "inertia x", "scenario", "strategy", "peak N m", "rms N m", "vs 0 A", "switches"
    );
    for r in rows.iter().filter(|r| r.sensor == reference) {
        println!(
            "{:<10} {:<18} {:<18} {:>10.4} {:>10.4} {:>10} {:>9}",
            r.ring_inertia_factor,
            r.scenario,
            r.strategy,
            r.peak_nm,
            r.rms_nm,
            r.peak_vs_passive.map_or("-".into(), |v| format!("{v:.3}")),
            r.switches
        );
    }
}
