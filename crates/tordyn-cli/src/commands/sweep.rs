//! `tordyn sweep MODEL`: amplitude characteristics (paper Figs. 10-11): for each current and
//! load frequency the periodic steady state of the nonlinear train, and the amplitude of every
//! sensor at the load frequency (FFT) and as half peak-to-peak. Parallel over the points, with
//! a progress bar; finished points go to `sweep.partial.jsonl` so an interrupted sweep resumes
//! (see [`resume`]).

mod resume;

use std::io::Write;
use std::path::PathBuf;
use std::sync::Mutex;

use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use tordyn_core::integration::steady::{
    damper_parameters, steady_operating_point, steady_point, SteadyPoint, SteadySettings,
};

use tordyn_core::integration::sweep_peak::{refine_sweep_peak, SweepPeak};

use super::grid::Range;
use super::load_model;
use super::structure::{build, file_load, DriveArgs, TimeModel};
use crate::output::plot::chart::{self, Axes, Series};
use crate::output::{self, OutputFile};
use crate::InputError;

#[derive(Args)]
pub struct SweepArgs {
    /// Model file (TOML).
    pub model: PathBuf,
    /// Constant coil currents, A, comma list [default: round steps over the range the dampers
    /// admit, as the study's; e.g. 0,0.5,1,1.5 up to 1.5 A].
    #[arg(long, value_delimiter = ',', value_name = "A,...", value_parser = super::values::current_a)]
    pub currents: Vec<f64>,
    /// Load frequencies A:B:STEP, Hz [default: the model's band, from its modes, on its grid
    /// step (0.5 Hz for a first mode of 50-100 Hz), coarser beyond 600 points; see docs/tutorial.md, "Frequency band"].
    #[arg(long = "f", value_name = "A:B:STEP")]
    pub f: Option<Range>,
    /// Load amplitude, N m (default: the model's harmonic load).
    #[arg(long, value_parser = super::values::amplitude_nm)]
    pub amplitude: Option<f64>,
    /// Structural model (by default the hybrid model in its time-domain form, as in every
    /// time-domain command).
    #[arg(long = "model", value_enum, default_value_t = TimeModel::Modal)]
    pub structure: TimeModel,
    /// Neglect the friction torque M_F (viscous dampers only, as the FRF).
    #[arg(long)]
    pub no_friction: bool,
    #[command(flatten)]
    pub drive: DriveArgs,
    /// Print the curves as JSON.
    #[arg(long)]
    pub json: bool,
    /// Output directory for sweep.csv, sweep.json and sweep.svg (and the resume file). Optional
    /// with --json (then nothing is written and an interrupted sweep cannot resume).
    #[arg(long, value_name = "DIR", required_unless_present = "json")]
    pub out: Option<PathBuf>,
}

pub fn run(args: &SweepArgs) -> anyhow::Result<()> {
    let model = load_model(&args.model)?;
    let (station, file_amplitude, _) = file_load(&model)
        .ok_or_else(|| InputError(format!("{} has no harmonic [[load]]", args.model.display())))?;
    let amplitude = args.amplitude.unwrap_or(file_amplitude);
    let currents = if args.currents.is_empty() {
        super::study::default_currents_a(&model)
    } else {
        args.currents.clone()
    };
    let f_grid =
        super::band::grid_or_default(args.f, &model, "sweep", super::band::GridUse::Sweep)?;
    if f_grid.start <= 0.0 {
        return Err(InputError(
            "sweep frequencies must be > 0 Hz (a steady state at 0 Hz is static)".into(),
        )
        .into());
    }
    let mut extrapolated = Vec::new();
    for &i in &currents {
        let (_, _, ex) =
            damper_parameters(&model, i).map_err(|e| InputError(format!("--currents {i}: {e}")))?;
        extrapolated.push(ex);
    }
    let freqs = f_grid.values();
    let settings = SteadySettings {
        load: (station, amplitude),
        friction: !args.no_friction,
        drive: args.drive.steady(&model)?,
        ..SteadySettings::resolving(freqs[freqs.len() - 1])
    };
    check_work(&freqs, currents.len(), &settings)?;
    let drive_name = args.drive.resolve(&model)?.as_str();
    let structure = build(&model, args.structure, freqs[freqs.len() - 1], 12)?;
    let operating = steady_operating_point(&model, structure.as_ref(), &settings)
        .map_err(|e| InputError(format!("operating point: {e}")))?;
    if let (Some(op), false) = (&operating, args.json) {
        println!(
            "operating point: {:.1} rpm; every point starts there",
            op.speed_rpm
        );
    }
    let model_bytes = std::fs::read(&args.model)
        .map_err(|e| InputError(format!("cannot read {}: {e}", args.model.display())))?;
    let header = resume::header(&resume::SweepKey {
        model_bytes: &model_bytes,
        structural_model: args.structure.as_str(),
        load_station: &model.stations[station].name,
        settings: &settings,
        currents_a: &currents,
        band_hz: [f_grid.start, f_grid.end, f_grid.step],
    });
    let names: Vec<String> = model.sensors.iter().map(|s| s.name.clone()).collect();
    let grid: Vec<(f64, f64)> = currents
        .iter()
        .flat_map(|&i| freqs.iter().map(move |&f| (i, f)))
        .collect();
    // The directories this run creates go again on failure (the guards), but stay after an
    // interrupt when they hold the resume file.
    let out = args.out.as_deref().map(output::staged);
    let created = match &out {
        Some(dir) => output::create_output_dir(dir)?,
        None => Vec::new(),
    };
    let partial_path = out.as_ref().map(|dir| dir.join(resume::FILE));
    let previous = match &partial_path {
        Some(path) => resume::read(path, &header, &grid, &names)?,
        None => resume::Resume::Fresh,
    };
    let partial = match &partial_path {
        Some(path) => Some(Mutex::new(
            resume::open(path, &header, &previous)
                .with_context(|| format!("cannot write {}", path.display()))?,
        )),
        None => None,
    };
    // From here the resume file is ours: removed on success and on failure, kept by an interrupt.
    let partial_guard = partial_path.as_deref().map(resume::RemoveWhenDone);
    if let (Some(partial_path), true) = (&partial_path, out.as_deref() == args.out.as_deref()) {
        // (Not inside a study: an interrupted study removes its work directory.)
        output::temporary::on_interrupt_say(format!(
            "the finished points are kept in {}: rerun the same command to resume",
            partial_path.display()
        ));
    }
    let mut done = match previous {
        resume::Resume::Fresh => Vec::new(),
        resume::Resume::Continue { points, .. } => points,
    };
    let todo: Vec<(f64, f64)> = grid
        .iter()
        .copied()
        .filter(|(i, f)| {
            !done
                .iter()
                .any(|p| p.current_a == *i && p.frequency_hz == *f)
        })
        .collect();
    let resumed = done.len();
    let bar = ProgressBar::new(todo.len() as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{msg} [{bar:40}] {pos}/{len} points, {elapsed} elapsed, ETA {eta}",
        )
        .map_err(|e| anyhow::anyhow!("{e}"))?
        .progress_chars("=> "),
    );
    bar.set_message(format!(
        "sweep ({} model{})",
        args.structure.as_str(),
        if resumed > 0 {
            format!(", {resumed} points resumed")
        } else {
            String::new()
        }
    ));
    let started = std::time::Instant::now();
    let fresh: Vec<SteadyPoint> = todo
        .par_iter()
        .map(|&(i, f)| {
            let p =
                steady_point(&model, structure.as_ref(), f, i, &settings).with_context(|| {
                    // A grid frequency in six digits (60.99749197492645 Hz was float noise).
                    format!(
                        "steady state at {} A, {} Hz",
                        output::current_label(i),
                        tordyn_core::limits::readable(f)
                    )
                })?;
            // One write per line: an interruption can cut only the last line.
            let line = format!("{}\n", serde_json::to_string(&p)?);
            if let (Some(Ok(mut file)), Some(path)) =
                (partial.as_ref().map(|m| m.lock()), &partial_path)
            {
                file.write_all(line.as_bytes())
                    .with_context(|| format!("cannot write {}", path.display()))?;
            }
            bar.inc(1);
            Ok(p)
        })
        .collect::<anyhow::Result<_>>()?;
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    done.extend(fresh);
    done.sort_by(|a, b| {
        a.current_a
            .total_cmp(&b.current_a)
            .then(a.frequency_hz.total_cmp(&b.frequency_hz))
    });
    if done
        .iter()
        .any(|p| p.amplitudes.iter().any(|a| !a.fft.is_finite()))
    {
        anyhow::bail!("a steady-state amplitude is not finite: numerical failure, nothing written");
    }
    let drive_names: Vec<String> = done
        .iter()
        .map(|p| {
            p.drive_torques
                .iter()
                .map(|a| a.sensor.clone())
                .collect::<Vec<_>>()
        })
        .max_by_key(Vec::len)
        .unwrap_or_default();
    // Every curve's peak refined between grid points by steady states of its own.
    let pairs: Vec<(f64, usize)> = currents
        .iter()
        .flat_map(|&i| (0..names.len()).map(move |k| (i, k)))
        .collect();
    let peaks: Vec<Option<SweepPeak>> = pairs
        .par_iter()
        .map(|&(i, k)| {
            let points: Vec<(f64, f64)> = done
                .iter()
                .filter(|p| p.current_a == i)
                .map(|p| (p.frequency_hz, p.amplitudes[k].fft))
                .collect();
            refine_sweep_peak(&model, structure.as_ref(), i, k, &points, &settings)
                .with_context(|| format!("refining the peak of {} at {i} A", names[k]))
        })
        .collect::<anyhow::Result<_>>()?;
    if peaks.iter().flatten().any(|p| !p.amplitude.is_finite()) {
        anyhow::bail!("a refined peak is not finite: numerical failure, nothing written");
    }
    let peak_of = |i: f64, k: usize| {
        pairs
            .iter()
            .position(|&(c, s)| c == i && s == k)
            .and_then(|n| peaks[n])
    };
    let mut curves = Vec::new();
    for &i in &currents {
        let pts: Vec<&SteadyPoint> = done.iter().filter(|p| p.current_a == i).collect();
        for (k, name) in names.iter().enumerate() {
            let unit = model
                .sensor(name)
                .map_or("nm", |s| super::grid::unit_suffix(&s.kind));
            let peak = peak_of(i, k).map(|p| {
                serde_json::json!({
                    "frequency_hz": p.frequency_hz,
                    format!("amplitude_{unit}"): p.amplitude,
                    "refined": p.refined,
                    "evaluations": p.evaluations,
                    "unbounded": p.unbounded,
                })
            });
            curves.push(serde_json::json!({
                "peak": peak,
                "current_a": i,
                "sensor": name,
                "frequency_hz": pts.iter().map(|p| p.frequency_hz).collect::<Vec<_>>(),
                format!("amplitude_{unit}"): pts.iter().map(|p| p.amplitudes[k].fft).collect::<Vec<_>>(),
                format!("half_peak_to_peak_{unit}"): pts.iter().map(|p| p.amplitudes[k].half_peak_to_peak).collect::<Vec<_>>(),
                "periodic": pts.iter().map(|p| p.periodic).collect::<Vec<_>>(),
                "periods": pts.iter().map(|p| p.periods).collect::<Vec<_>>(),
                "steps_per_period": pts.iter().map(|p| p.steps_per_period).collect::<Vec<_>>(),
                "remaining_change": pts.iter().map(|p| p.remaining_change).collect::<Vec<_>>(),
                "amplitude_spread": pts.iter().map(|p| p.amplitude_spread).collect::<Vec<_>>(),
                "extrapolated": pts.first().is_some_and(|p| p.extrapolated),
            }));
        }
    }
    let not_periodic = done.iter().filter(|p| !p.periodic).count();
    // Of those, the points whose amplitude is bounded within the sweep's tolerance all the
    // same: a beat of free modes that neither decays nor grows (an undamped train), whose
    // excursion about its mean bounds the amplitude's error.
    let spreads: Vec<f64> = done
        .iter()
        .filter(|p| !p.periodic)
        .filter_map(|p| p.amplitude_spread)
        .collect();
    let within = spreads.iter().filter(|&&s| s <= settings.tolerance).count();
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "model": model.name, "structural_model": args.structure.as_str(), "drive": drive_name, "coupling": args.drive.coupling(), "operating_point": operating, "load_station": model.stations[station].name,
        "load_amplitude_nm": amplitude, "friction": settings.friction, "points": done.len(), "not_periodic": not_periodic, "not_periodic_within_tolerance": within, "tolerance": settings.tolerance, "curves": curves,
    }))?;
    let csv = output::csv_string(|w| {
        let mut header = vec![
            "current_a".to_string(),
            "frequency_hz".into(),
            "periodic".into(),
            "periods".into(),
            "steps_per_period".into(),
            "remaining_change".into(),
            "amplitude_spread".into(),
            "events".into(),
            "extrapolated".into(),
        ];
        for n in &names {
            header.push(format!("{n}_fft"));
            header.push(format!("{n}_half_peak_to_peak"));
        }
        for n in &drive_names {
            header.push(format!("{n}_torque_fft"));
            header.push(format!("{n}_torque_half_peak_to_peak"));
        }
        w.write_record(&header)?;
        for p in &done {
            let mut row = vec![
                format!("{}", p.current_a),
                format!("{}", p.frequency_hz),
                p.periodic.to_string(),
                p.periods.to_string(),
                p.steps_per_period.to_string(),
                p.remaining_change
                    .map_or(String::new(), |r| format!("{r:.3e}")),
                p.amplitude_spread
                    .map_or(String::new(), |r| format!("{r:.3e}")),
                p.events.to_string(),
                p.extrapolated.to_string(),
            ];
            for a in &p.amplitudes {
                row.push(format!("{:.9e}", a.fft));
                row.push(format!("{:.9e}", a.half_peak_to_peak));
            }
            for k in 0..drive_names.len() {
                // A point resumed from an older run may lack the drive torques: empty fields.
                match p.drive_torques.get(k) {
                    Some(a) => row.extend([
                        format!("{:.9e}", a.fft),
                        format!("{:.9e}", a.half_peak_to_peak),
                    ]),
                    None => row.extend([String::new(), String::new()]),
                }
            }
            w.write_record(&row)?;
        }
        Ok(())
    })?;
    // One legend for every panel: a current whose M_F and d come from extrapolating the
    // characteristic says so, and is drawn dashed, in the sensor panels and the motor's alike.
    let curve = |i: f64, ex: bool, pts: Vec<(f64, f64)>| {
        let mut s = Series::line(
            format!(
                "i = {} A{}",
                output::current_label(i),
                if ex { " (extrapolated)" } else { "" }
            ),
            pts,
        );
        s.dashed = ex;
        s
    };
    let mut panels: Vec<(Axes, Vec<Series>)> = names
        .iter()
        .enumerate()
        .filter(|(k, _)| matches!(model.sensors[*k].kind, tordyn_core::model::SensorKind::Torque { .. }))
        .map(|(k, name)| {
            let series = currents
                .iter()
                .zip(&extrapolated)
                .map(|(&i, &ex)| {
                    let pts = done.iter().filter(|p| p.current_a == i).map(|p| (p.frequency_hz, p.amplitudes[k].fft)).collect();
                    curve(i, ex, pts)
                })
                .collect();
            let mut axes = Axes::new(format!("{}: amplitude characteristic at {name} (paper Figs. 10-11), load {amplitude} N m, {drive_name} drive", model.name), "Load frequency [Hz]", format!("Torque amplitude at {name} [N m]"));
            axes.y_log = true;
            (axes, series)
        })
        .collect();
    if let Some(motor) = drive_names.first() {
        // The motor's own torque at the load frequency (paper sec. 5: the motor answers the
        // brake's excitation with a torque component of the same frequency).
        let series = currents
            .iter()
            .zip(&extrapolated)
            .map(|(&i, &ex)| {
                let pts = done
                    .iter()
                    .filter(|p| p.current_a == i)
                    .filter_map(|p| Some((p.frequency_hz, p.drive_torques.first()?.fft)))
                    .collect();
                curve(i, ex, pts)
            })
            .collect();
        let mut axes = Axes::new(
            format!(
                "{}: electro-magnetic torque of motor {motor} at the load frequency (eq. 4.1)",
                model.name
            ),
            "Load frequency [Hz]",
            "Motor torque amplitude [N m]",
        );
        axes.y_log = true;
        panels.push((axes, series));
    }
    let files = vec![
        OutputFile::new("sweep.csv", csv),
        OutputFile::new("sweep.json", json.clone()),
        OutputFile::new(
            "sweep.svg",
            chart::svg((1000, 420 * panels.len().max(1) as u32), 1, &panels)?,
        ),
    ];
    if let Some(dir) = &args.out {
        output::write_all(dir, &files)?;
    }
    drop(partial_guard);
    created
        .into_iter()
        .for_each(output::temporary::Temporary::keep);
    if args.json {
        println!("{json}");
        return Ok(());
    }
    println!("{} - amplitude characteristics ({} model, {drive_name} drive, load {amplitude} N m at {}, friction {}): {} points ({} resumed) in {wall:.1} s", model.name, args.structure.as_str(), model.stations[station].name, if settings.friction { "on" } else { "off" }, done.len(), resumed);
    for &i in &currents {
        for (k, name) in names.iter().enumerate().filter(|(k, _)| {
            matches!(
                model.sensors[*k].kind,
                tordyn_core::model::SensorKind::Torque { .. }
            )
        }) {
            if let Some(p) = peak_of(i, k) {
                if p.unbounded {
                    println!(
                        "  i = {i} A, {name}: peak unbounded (an undamped resonance near {:.3} Hz; \
                         at least {:.3} N m there)",
                        p.frequency_hz, p.amplitude
                    );
                    continue;
                }
                println!(
                    "  i = {i} A, {name}: peak {:.3} N m at {:.3} Hz{}",
                    p.amplitude,
                    p.frequency_hz,
                    if p.refined { "" } else { " (the band's end)" }
                );
            }
        }
    }
    if not_periodic > 0 {
        println!(
            "  note: {not_periodic} points did not reach a periodic state within {} s or {} load periods (beating); their amplitudes are over the last periods, and {within} of them stay within the tolerance {} of their mean over the run's second half (amplitude_spread in sweep.csv/json)",
            settings.max_duration_s,
            tordyn_core::integration::steady::MIN_PERIODS_ALLOWED,
            settings.tolerance
        );
    }
    if let Some(dir) = &args.out {
        println!(
            "wrote sweep.csv, sweep.json, sweep.svg to {}",
            dir.display()
        );
    }
    Ok(())
}

/// Refuse, before any run, a sweep whose work exceeds the limits: the steps of its longest
/// point and of the whole sweep (a low band start costs periods of many steps, not simulated
/// seconds: a drill string's 0.002 Hz is as cheap as the lab rig's 0.5 Hz on its own grid).
pub fn check_work(freqs: &[f64], currents: usize, settings: &SteadySettings) -> anyhow::Result<()> {
    tordyn_core::integration::steady::check_sweep_work(
        freqs,
        currents,
        settings,
        (
            "raise the lowest frequency of --f (below ~0.1 Hz a period takes millions of steps)",
            "choose fewer frequencies (a larger STEP in --f) or fewer --currents",
        ),
    )
    .map_err(|e| InputError(e.to_string()))?;
    Ok(())
}
