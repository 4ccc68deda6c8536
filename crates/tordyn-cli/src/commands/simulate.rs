//! `tordyn simulate MODEL`: time histories of the nonlinear train (exact Bingham stick-slip)
//! under harmonic brake excitation for several constant currents (paper Figs. 8-9).

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use rayon::prelude::*;
use tordyn_core::integration::steady::{
    damper_parameters, simulate_refined, steps_per_period, SteadySettings,
};
use tordyn_core::integration::{SimOptions, Start, TimeHistory};
use tordyn_core::limits::readable;
use tordyn_core::motor::{model_drives, operating_point_on};
use tordyn_core::signal::spectrum::{amplitude_at, half_peak_to_peak};

use super::load_model;
use super::structure::{
    build, dynamic_loads, file_load, full_loads, DriveArgs, DriveKind, TimeModel,
};
use crate::output::plot::chart::{self, Axes, Series};
use crate::output::{self, OutputFile};
use crate::InputError;

#[derive(Args)]
pub struct SimulateArgs {
    /// Model file (TOML).
    pub model: PathBuf,
    /// Constant coil currents, A (one run each) [default: round steps over the range the
    /// dampers admit, as the sweep's and the study's; e.g. 0,0.5,1,1.5 up to 1.5 A].
    #[arg(long, value_delimiter = ',', value_parser = super::values::current_a)]
    pub current: Vec<f64>,
    /// Load frequency, Hz (default: the model's harmonic load). All dynamic loads of the file act
    /// (harmonic, step, chirp, table); with `--drive ideal` their constant means are left out
    /// (the ideal drive balances them), with the machines they act on the motor.
    #[arg(long, value_parser = super::values::load_frequency_hz)]
    pub load_frequency: Option<f64>,
    /// Load amplitude, N m (default: the model's harmonic load).
    #[arg(long, value_parser = super::values::amplitude_nm)]
    pub amplitude: Option<f64>,
    /// Simulated time, s (default: 25 load periods, rounded up to 1, 2 or 5 times a power of
    /// ten: 0.5 s at 54.4 Hz; with --start-up 1).
    #[arg(long, value_parser = super::values::duration_s)]
    pub duration: Option<f64>,
    /// Structural model (by default the hybrid model in its time-domain form, as in every
    /// time-domain command).
    #[arg(long = "model", value_enum, default_value_t = TimeModel::Modal)]
    pub structure: TimeModel,
    /// Start at rest instead of the linear harmonic steady state (at the operating point with
    /// machines); the figure then shows the whole run from t = 0.
    #[arg(long)]
    pub from_rest: bool,
    #[command(flatten)]
    pub drive: DriveArgs,
    /// Direct-on-line start-up of the asynchronous motor from standstill against the loads'
    /// mean torque, at the first --current: speed, motor torque, stator current and the
    /// torque sensors' torques (startup.*).
    #[arg(long)]
    pub start_up: bool,
    /// Print simulate.json's (startup.json's) contents to standard output instead of the
    /// summary.
    #[arg(long)]
    pub json: bool,
    /// Output directory for simulate.csv, events.csv, simulate.json and simulate.svg
    /// (optional with --json).
    #[arg(long, value_name = "DIR", required_unless_present = "json")]
    pub out: Option<PathBuf>,
    /// With --controller: the loop (sampling, sensors, measurement model) of this control
    /// file [default: every model sensor at 1 kHz, ideal measurement].
    #[arg(long, value_name = "FILE", requires = "controller")]
    pub control: Option<PathBuf>,
    #[command(flatten)]
    pub remote: super::remote::RemoteArgs,
}

pub fn run(args: &SimulateArgs) -> anyhow::Result<()> {
    let model = load_model(&args.model)?;
    if args.start_up {
        return super::startup::run(args, &model);
    }
    let (station, file_amplitude, file_frequency) = file_load(&model).ok_or_else(|| {
        InputError(format!(
            "{} has no harmonic [[load]] to excite the train",
            args.model.display()
        ))
    })?;
    let f = args.load_frequency.unwrap_or(file_frequency);
    let amplitude = args.amplitude.unwrap_or(file_amplitude);
    let duration = args.duration.unwrap_or_else(|| default_duration_s(f));
    if !(f > 0.0 && f.is_finite() && duration > 0.0 && amplitude.is_finite()) {
        return Err(InputError(
            "need --load-frequency > 0, --duration > 0 and a finite --amplitude".into(),
        )
        .into());
    }
    check_whole_period(duration, f)?;
    let currents = if args.current.is_empty() {
        super::study::default_currents_a(&model)
    } else {
        args.current.clone()
    };
    for &i in &currents {
        damper_parameters(&model, i).map_err(|e| InputError(format!("--current {i}: {e}")))?;
    }
    // The step resolves the model's band (its damper's modes, with margin) and the load.
    let resolve_hz = super::band::of_model(&model, "simulate")
        .map_or(f, |b| super::band::default_band_hz(&b)[1])
        .max(f);
    let structure = build(&model, args.structure, resolve_hz, 12)?;
    let per = steps_per_period(
        f,
        &SteadySettings {
            min_steps_per_period: 256,
            resolve_hz,
            ..SteadySettings::default()
        },
    );
    let steps = duration * f * per as f64;
    // Every step of every run is recorded into simulate.csv: bounded with the work, before
    // the first run.
    tordyn_core::limits::check_time_runs(
        currents.len(),
        steps,
        structure.dofs(),
        (steps + 1.0) * currents.len() as f64,
        &format!(
            "shorten --duration, give fewer --current values or lower --load-frequency ({per} \
             steps per load period of {} Hz)",
            tordyn_core::limits::readable(f)
        ),
    )
    .map_err(|e| InputError(e.to_string()))?;
    let drive = args.drive.resolve(&model)?;
    let (excitation, drives, start) = match drive {
        DriveKind::Ideal => (
            dynamic_loads(&model, &args.model, Some((f, amplitude)))?,
            Vec::new(),
            if args.from_rest {
                Start::Rest
            } else {
                Start::Harmonic { frequency_hz: f }
            },
        ),
        DriveKind::Machines => {
            let loads = full_loads(&model, &args.model, Some((f, amplitude)))?;
            let (drives, excitation) = model_drives(&model, &loads);
            let drives: Vec<_> = drives.into_iter().map(|d| d.settled()).collect();
            let op = operating_point_on(structure.as_ref(), &drives, &excitation)
                .map_err(|e| InputError(format!("operating point: {e}")))?;
            let start = Start::Operating {
                speed_rad_s: op.speed_rad_s,
                frequency_hz: (!args.from_rest).then_some(f),
            };
            (excitation, drives, start)
        }
    };
    if args.remote.controller.is_some() {
        // One run from the first --current, the set-points from the server.
        let load = format!(
            "{} - {} model, load {amplitude} N m at {f} Hz on {}",
            model.name,
            args.structure.as_str(),
            model.stations[station].name
        );
        return super::remote::simulate(
            &load,
            &model,
            &args.remote,
            args.control.as_ref(),
            structure.as_ref(),
            &excitation,
            &drives,
            start,
            duration,
            currents.first().copied().unwrap_or(0.0),
            args.out.as_deref(),
            args.json,
        );
    }
    // Each run with the steps per period it needed (refined where a sharp resonance at the load
    // frequency asks for it: the step's warping must not move the linear steady state).
    let runs: Vec<(f64, TimeHistory, bool, usize)> = currents
        .par_iter()
        .map(|&i| {
            let (mf, d, extrapolated) = damper_parameters(&model, i)?;
            let options = SimOptions {
                steady: None,
                dt_s: 1.0 / (f * per as f64),
                duration_s: duration,
                record_every: 1,
                start,
                friction_nm: mf,
                viscous_nms_per_rad: d,
                coupling: args.drive.coupling(),
            };
            // Settings the run cannot honour (a tanh band too narrow for the step limit) are the
            // model's or the command line's fault: exit 2.
            let (h, per_run) = simulate_refined(
                &model,
                structure.as_ref(),
                &excitation,
                &drives,
                options,
                per,
            )
            .map_err(|e| match e {
                tordyn_core::integration::SimError::Settings(m) => {
                    anyhow::Error::new(InputError(format!("simulation at {i} A: {m}")))
                }
                e => anyhow::Error::new(e).context(format!("simulation at {i} A failed")),
            })?;
            Ok((i, h, extrapolated, per_run))
        })
        .collect::<anyhow::Result<_>>()?;
    let names: Vec<String> = model.sensors.iter().map(|s| s.name.clone()).collect();
    let dampers: Vec<String> = model.dampers.iter().map(|d| d.name.clone()).collect();
    let csv = output::csv_string(|w| {
        let mut header = vec!["current_a".to_string(), "time_s".into()];
        header.extend(names.iter().cloned());
        header.extend(dampers.iter().map(|d| format!("slip_{d}_rad_s")));
        header.extend(dampers.iter().map(|d| format!("torque_{d}_nm")));
        header.extend(drives.iter().map(|d| format!("drive_torque_{}_nm", d.name)));
        w.write_record(&header)?;
        let mut f = output::Fields::default();
        for (i, h, _, _) in &runs {
            let current = format!("{i}");
            for k in 0..h.time_s.len() {
                w.write_field(&current)?;
                f.number(w, h.time_s[k])?;
                for (_, y) in &h.sensors {
                    f.number(w, y[k])?;
                }
                for y in h.slip_rad_s.iter().chain(&h.damper_torque_nm) {
                    f.number(w, y[k])?;
                }
                for d in &h.drives {
                    f.number(w, d.torque_nm[k])?;
                }
                f.end(w)?;
            }
        }
        Ok(())
    })?;
    let events = output::csv_string(|w| {
        w.write_record(["current_a", "time_s", "damper", "event"])?;
        for (i, h, _, _) in &runs {
            for e in &h.events {
                w.write_record([
                    format!("{i}"),
                    format!("{:.12e}", e.time_s),
                    dampers[e.damper].clone(),
                    e.kind.name().to_string(),
                ])?;
            }
        }
        Ok(())
    })?;
    // Amplitudes over the last whole load periods, at most 4 (the final sample closes the last
    // period); check_whole_period made sure there is at least one.
    let periods = ((duration * f).floor() as usize).min(4);
    let mut amplitudes: Vec<Vec<(f64, f64)>> = Vec::new();
    for (i, h, _, per_run) in &runs {
        let take = per_run * periods;
        let mut per_sensor = Vec::new();
        for (name, y) in &h.sensors {
            let start = y.len().checked_sub(1 + take).with_context(|| {
                format!("the run at {i} A holds fewer than {periods} whole load periods")
            })?;
            let tail = &y[start..y.len() - 1];
            let (a, hpp) = (amplitude_at(tail, periods), half_peak_to_peak(tail));
            if !(a.is_finite() && hpp.is_finite()) {
                anyhow::bail!(
                    "the amplitude at {name} at {i} A is not finite: numerical failure, nothing written"
                );
            }
            per_sensor.push((a, hpp));
        }
        amplitudes.push(per_sensor);
    }
    let summary: Vec<serde_json::Value> = runs
        .iter()
        .zip(&amplitudes)
        .map(|((i, h, extrapolated, per_run), amps)| {
            let amps: Vec<serde_json::Value> = h
                .sensors
                .iter()
                .zip(amps)
                .map(|((name, _), (a, hpp))| {
                    let unit = model
                        .sensor(name)
                        .map_or("nm", |s| super::grid::unit_suffix(&s.kind));
                    serde_json::json!({ "sensor": name, format!("amplitude_{unit}"): a, format!("half_peak_to_peak_{unit}"): hpp })
                })
                .collect();
            serde_json::json!({ "current_a": i, "extrapolated": extrapolated, "steps_per_period": per_run, "dt_s": 1.0 / (f * *per_run as f64), "events": h.events.len(), "energy": h.energy, "last_periods": periods, "amplitudes": amps })
        })
        .collect();
    let json = serde_json::to_string_pretty(
        &serde_json::json!({ "model": model.name, "structural_model": args.structure.as_str(), "drive": drive.as_str(), "coupling": args.drive.coupling(), "load_station": model.stations[station].name, "load_amplitude_nm": amplitude, "load_frequency_hz": f, "dt_s": 1.0 / (f * per as f64), "runs": summary }),
    )?;
    // Figs. 8-9: the last 10 load periods (or the whole run) at each torque sensor, currents
    // overlaid; from rest the whole run from t = 0 (the transient is what that run is for).
    let window = if args.from_rest {
        duration
    } else {
        duration.min(10.0 / f)
    };
    let panels: Vec<(Axes, Vec<Series>)> = names
        .iter()
        .enumerate()
        .filter(|(k, _)| {
            matches!(
                model.sensors[*k].kind,
                tordyn_core::model::SensorKind::Torque { .. }
            )
        })
        .map(|(k, name)| {
            let series = runs
                .iter()
                .map(|(i, h, ex, _)| {
                    let pts = h
                        .time_s
                        .iter()
                        .zip(&h.sensors[k].1)
                        .filter(|(t, _)| **t >= duration - window)
                        .map(|(t, y)| (*t, *y))
                        .collect();
                    Series::line(
                        format!(
                            "i = {} A{}",
                            output::current_label(*i),
                            if *ex { " (extrapolated)" } else { "" }
                        ),
                        pts,
                    )
                })
                .collect();
            (
                Axes::new(
                    format!(
                        "{}: {} at {name}, load {amplitude} N m at {f} Hz ({}, {} drive)",
                        model.name,
                        match drive {
                            DriveKind::Ideal => "dynamic torque",
                            DriveKind::Machines => "torque (mean load included)",
                        },
                        args.structure.as_str(),
                        drive.as_str()
                    ),
                    "Time [s]",
                    format!("Torque at {name} [N m]"),
                ),
                series,
            )
        })
        .collect();
    let height = 380 * panels.len().max(1) as u32;
    let files = vec![
        OutputFile::new("simulate.csv", csv),
        OutputFile::new("events.csv", events),
        OutputFile::new("simulate.json", json.clone()),
        OutputFile::new("simulate.svg", chart::svg((1000, height), 1, &panels)?),
    ];
    if !output::deliver(
        args.out.as_deref(),
        &files,
        args.json.then_some(json.as_str()),
    )? {
        return Ok(());
    }
    println!(
        "{} - {} model, load {amplitude} N m at {f} Hz on {}, {} s, dt {:.3e} s",
        model.name,
        args.structure.as_str(),
        model.stations[station].name,
        duration,
        1.0 / (f * per as f64)
    );
    for ((i, h, ex, per_run), amps) in runs.iter().zip(&amplitudes) {
        let amps: Vec<String> = h
            .sensors
            .iter()
            .zip(amps)
            .map(|((n, _), (a, _))| format!("{n} {a:.4}"))
            .collect();
        let refined = if *per_run > per {
            format!(" (step refined to {per_run} per period: a sharp resonance)")
        } else {
            String::new()
        };
        println!("  i = {i} A{}{refined}: {} stick-slip events, energy residual {:.1e}; amplitude over the last {periods} periods: {}", if *ex { " (extrapolated)" } else { "" }, h.events.len(), h.energy.relative_residual, amps.join(", "));
    }
    output::say_wrote(
        "simulate.csv, events.csv, simulate.json, simulate.svg",
        args.out.as_deref(),
    );
    Ok(())
}

/// The amplitudes are taken over whole load periods: refuse a run shorter than one period
/// (it would report none) before anything runs, naming the duration it needs.
fn check_whole_period(duration_s: f64, f_hz: f64) -> Result<(), InputError> {
    use super::values::MAX_DURATION_S;
    if duration_s * f_hz >= 1.0 {
        return Ok(());
    }
    let period = 1.0 / f_hz;
    if period > MAX_DURATION_S {
        return Err(InputError(format!(
            "one load period at {f_hz:e} Hz lasts {period:.3e} s, longer than the {MAX_DURATION_S:e} s \
             limit of --duration (the amplitudes are taken over whole periods): set \
             --load-frequency to at least {} Hz",
            round_up(1.0 / MAX_DURATION_S)
        )));
    }
    Err(InputError(format!(
        "--duration {} s is shorter than one load period ({} s at {} Hz): \
         the amplitudes are taken over the last whole periods (up to 4); set --duration to at \
         least {} s (one period){}",
        readable(duration_s),
        readable(period),
        readable(f_hz),
        round_up(period),
        if 4.0 * period <= MAX_DURATION_S {
            format!(", {} s for 4", round_up(4.0 * period))
        } else {
            String::new()
        }
    )))
}

/// The default duration at load frequency `f_hz`: 25 load periods (amplitudes over the last
/// 4, the figure over the last ones), rounded up to 1, 2 or 5 times a power of ten, s.
pub fn default_duration_s(f_hz: f64) -> f64 {
    let raw = 25.0 / f_hz;
    let decade = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * decade)
        .find(|d| *d >= raw * (1.0 - 1e-12))
        .unwrap_or(10.0 * decade)
}

/// `x` rounded up to 4 significant digits, so that the printed minimum is enough.
fn round_up(x: f64) -> f64 {
    let scale = 10f64.powi(3 - x.log10().floor() as i32);
    (x * scale).ceil() / scale
}
