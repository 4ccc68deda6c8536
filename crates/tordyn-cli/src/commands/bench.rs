//! `tordyn bench WORKLOAD MODEL`: time one library computation in process, N times, and print
//! JSON with the median wall and CPU times and the results, for comparisons with other programs
//! (bench/peer/run.sh compares with openTorsion and scipy; docs/benchmarks.md).
//!
//! Only the computation is timed: reading the model, process start and printing are not. The
//! results come from the last run, so a caller can check that the timed work was right.

use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, ValueEnum};
use serde_json::json;
use tordyn_core::frequency_response::{evaluator, Path};
use tordyn_core::integration::fem::FemStructure;
use tordyn_core::integration::{simulate, Excitation, SimOptions, Start};
use tordyn_core::modal::{analyze_modes, ModeOptions};

use super::grid::{evaluable_hz, input_station, sensor_names, Range};
use super::load_model;
use crate::InputError;

/// The computation to time.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum Workload {
    /// Lowest `--count` undamped FEM modes (model file's mesh): frequencies, Hz.
    Modes,
    /// FEM frequency response of `--sensor` to a unit torque at `--input` on the `--f` grid, one
    /// frequency after the other on one thread (every damper at d = 0): |H| and phase.
    Frf,
    /// FEM time integration from rest under the model's loads (with their means), ideal drive,
    /// dampers without friction at d = 0: every sensor's history.
    Transient,
    /// One closed-loop run of `tordyn control`: `--strategy` in `--scenario` of `--control`
    /// at `--sampling-hz`; reports the wall time per simulated second.
    Control,
    /// `tordyn serve`'s round trip over loopback (docs/protocol.md): `--frames` measurement
    /// frames paced at each of `--rates` to an in-process server running `--strategy` of
    /// `--control` (default: its clipped-optimal), then `--realtime-s` of the simulator as
    /// the rig in real time at the last rate: p50/p99/max and missed deadlines.
    Serve,
}

#[derive(Args)]
pub struct BenchArgs {
    /// What to time.
    #[arg(value_enum)]
    pub workload: Workload,
    /// Model file (TOML).
    pub model: PathBuf,
    /// Timed repetitions (the median is reported).
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..=10_000))]
    pub repeat: u32,
    /// modes: number of modes, rigid-body modes included.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..=10_000))]
    pub count: u32,
    /// frf: frequency grid A:B:STEP, Hz (0 Hz is evaluated at 1 mHz).
    #[arg(long = "f", default_value = "1:200:1")]
    pub f: Range,
    /// frf: excitation station (default: the station of the first load, else the last).
    #[arg(long)]
    pub input: Option<String>,
    /// frf: response sensor (default: the first torque sensor, else the first sensor).
    #[arg(long)]
    pub sensor: Option<String>,
    /// transient: fixed time step, s.
    #[arg(long, default_value_t = 1e-5)]
    pub dt: f64,
    /// transient: duration, s.
    #[arg(long, default_value_t = 0.1)]
    pub duration: f64,
    /// transient: record every n-th step.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    pub record_every: u32,
    /// control: the control file.
    #[arg(long, value_name = "FILE")]
    pub control: Option<PathBuf>,
    /// control: the scenario (default: the control file's first).
    #[arg(long)]
    pub scenario: Option<String>,
    /// control: the strategy (default: the control file's first, as `serve`'s).
    #[arg(long)]
    pub strategy: Option<String>,
    /// control: the loop's sampling rate, Hz (replaces the file's).
    #[arg(long, default_value_t = 5000.0)]
    pub sampling_hz: f64,
    /// serve: sampling rates of the paced round trips, Hz.
    #[arg(long, value_delimiter = ',', default_value = "1000,10000")]
    pub rates: Vec<f64>,
    /// serve: frames per rate, at most 10^7 (each frame's latency is kept for the quantiles:
    /// 8 bytes a frame, 80 MB at the limit).
    #[arg(long, default_value_t = 100_000, value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    pub frames: u64,
    /// serve: seconds of the real-time run of the simulator against the server (0: none).
    #[arg(long, default_value_t = 60.0)]
    pub realtime_s: f64,
    /// serve: the server polls the controlling connection without sleeping (`serve --busy-poll`).
    #[arg(long)]
    pub busy_poll: bool,
    /// serve: pin the server's controlling thread to this processor (`serve --cpu`).
    #[arg(long, value_name = "N")]
    pub server_cpu: Option<usize>,
    /// serve: pin the client (this benchmark's simulator side) to this processor.
    #[arg(long, value_name = "N")]
    pub client_cpu: Option<usize>,
}

/// Median of `times` (sorted in place), s.
fn median(times: &mut [f64]) -> f64 {
    times.sort_by(f64::total_cmp);
    let n = times.len();
    if n % 2 == 1 {
        times[n / 2]
    } else {
        0.5 * (times[n / 2 - 1] + times[n / 2])
    }
}

/// CPU time of the whole process (all threads, idle-spinning workers included), s.
fn process_cpu_s() -> Option<f64> {
    #[cfg(unix)]
    {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: clock_gettime only writes into the timespec owned here.
        let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
        (rc == 0).then_some(ts.tv_sec as f64 + 1e-9 * ts.tv_nsec as f64)
    }
    #[cfg(not(unix))]
    None
}

/// Wall and CPU times, s, of each run.
struct Times {
    wall: Vec<f64>,
    cpu: Vec<f64>,
}

/// Run `work` `repeat` times; the times and the last result.
fn timed<T>(
    repeat: u32,
    mut work: impl FnMut() -> anyhow::Result<T>,
) -> anyhow::Result<(Times, T)> {
    let mut times = Times {
        wall: Vec::with_capacity(repeat as usize),
        cpu: Vec::with_capacity(repeat as usize),
    };
    let mut last = None;
    for _ in 0..repeat {
        let (start, cpu) = (Instant::now(), process_cpu_s());
        let r = work()?;
        times.wall.push(start.elapsed().as_secs_f64());
        if let (Some(a), Some(b)) = (cpu, process_cpu_s()) {
            times.cpu.push(b - a);
        }
        last = Some(r);
    }
    Ok((times, last.expect("repeat >= 1")))
}

pub fn run(args: &BenchArgs) -> anyhow::Result<()> {
    let model = load_model(&args.model)?;
    if args.workload == Workload::Serve {
        return super::bench_serve::run(args, &model);
    }
    let (mut times, result) = match args.workload {
        Workload::Modes => {
            let options = ModeOptions {
                count: args.count as usize,
                damped: false,
                ..ModeOptions::default()
            };
            let (times, modal) = timed(args.repeat, || {
                analyze_modes(&model, &options).map_err(super::modal_error)
            })?;
            let f: Vec<f64> = modal.modes.iter().map(|m| m.frequency_hz).collect();
            let rigid: Vec<bool> = modal.modes.iter().map(|m| m.rigid).collect();
            (
                times,
                json!({ "nodes": modal.nodes, "frequency_hz": f, "rigid": rigid }),
            )
        }
        Workload::Frf => {
            args.f.check_frequency("--f")?;
            let input = input_station(&model, args.input.as_deref())?;
            let name = &sensor_names(&model, args.sensor.as_slice())?[0];
            let sensor = model.sensor(name).expect("checked by sensor_names").kind;
            let freqs: Vec<f64> = args.f.values().into_iter().map(evaluable_hz).collect();
            let f_max = freqs.iter().copied().fold(1.0, f64::max);
            let d = vec![0.0; model.dampers.len()];
            let (times, h) = timed(args.repeat, || {
                // Assembly included: the peer assembles its matrices too.
                let r = evaluator(&model, Path::Fem, f_max)?;
                freqs
                    .iter()
                    .map(|&f| {
                        r.response(input, &sensor, &d, tordyn_core::units::hz_to_rad_s(f))
                            .map_err(|e| anyhow::Error::new(e).context("frequency response"))
                    })
                    .collect::<anyhow::Result<Vec<_>>>()
            })?;
            let magnitude: Vec<f64> = h.iter().map(|z| z.norm()).collect();
            let phase: Vec<f64> = h.iter().map(|z| z.arg()).collect();
            (
                times,
                json!({ "sensor": name, "frequency_hz": freqs, "magnitude": magnitude, "phase_rad": phase }),
            )
        }
        Workload::Transient => {
            if !(args.dt > 0.0 && args.duration > 0.0 && args.duration / args.dt <= 1e8) {
                return Err(InputError(format!(
                    "--dt and --duration must be > 0 with at most 1e8 steps, found {} s and {} s",
                    args.dt, args.duration
                ))
                .into());
            }
            let excitations: Vec<Excitation> = model
                .loads
                .iter()
                .filter_map(|l| {
                    Some(Excitation {
                        station: l.station,
                        torque: l.kind.time_function()?,
                    })
                })
                .collect();
            let n = model.dampers.len();
            let options = SimOptions {
                steady: None,
                dt_s: args.dt,
                duration_s: args.duration,
                record_every: args.record_every as usize,
                start: Start::Rest,
                friction_nm: vec![0.0; n],
                viscous_nms_per_rad: vec![0.0; n],
                coupling: Default::default(),
            };
            let (times, h) = timed(args.repeat, || {
                let structure = FemStructure::new(&model, &model.mesh);
                Ok(simulate(&model, &structure, &excitations, &[], &options)?)
            })?;
            let sensors: serde_json::Map<String, serde_json::Value> = h
                .sensors
                .iter()
                .map(|(name, v)| (name.clone(), json!(v)))
                .collect();
            (
                times,
                json!({ "steps": h.steps, "time_s": h.time_s, "sensors": sensors,
                        "energy_relative_residual": h.energy.relative_residual }),
            )
        }
        Workload::Control => control_workload(args, &model)?,
        Workload::Serve => unreachable!("handled above"),
    };
    let wall = times.wall.clone();
    let median_s = median(&mut times.wall);
    let cpu_median_s = (!times.cpu.is_empty()).then(|| median(&mut times.cpu));
    let out = json!({
        "workload": format!("{:?}", args.workload).to_lowercase(),
        "model": args.model.display().to_string(),
        "repeat": args.repeat,
        "median_s": median_s,
        "min_s": times.wall[0],
        "cpu_median_s": cpu_median_s,
        "times_s": wall,
        "result": result,
    });
    println!("{}", serde_json::to_string(&out)?);
    Ok(())
}

/// `bench control`: one run of `tordyn control` timed `--repeat` times (setup excluded: the
/// structure, the scenario and the operating point are built once).
fn control_workload(
    args: &BenchArgs,
    model: &tordyn_core::Model,
) -> anyhow::Result<(Times, serde_json::Value)> {
    use super::control::runs;
    use tordyn_core::control::scenario;
    let path = args
        .control
        .as_ref()
        .ok_or_else(|| InputError("bench control needs --control FILE".into()))?;
    let mut control = super::control::load_control(path)?;
    if !(args.sampling_hz > 0.0
        && args.sampling_hz <= tordyn_core::control::sampled::MAX_SAMPLING_HZ)
    {
        return Err(InputError(format!(
            "--sampling-hz {} is out of (0, 40000] Hz",
            args.sampling_hz
        ))
        .into());
    }
    control.loop_settings.sampling_hz = args.sampling_hz;
    let model = control.model_with_sensors(model).map_err(InputError)?;
    let (sensors, reference) = super::control::metric_sensors(&model, &control)?;
    // Without a name, the file's first (as every command that takes one).
    let pick = |what: &str, names: Vec<&str>, want: &Option<String>| {
        let chosen = match want {
            Some(w) => names.iter().position(|n| n == w),
            None => Some(0),
        };
        chosen.ok_or_else(|| {
            InputError(format!(
                "no {what} `{}` in the control file (it has: {})",
                want.clone().unwrap_or_default(),
                names.join(", ")
            ))
        })
    };
    let sc = pick(
        "scenario",
        control
            .scenarios
            .iter()
            .map(|s| s.scenario.name.as_str())
            .collect(),
        &args.scenario,
    )?;
    let st = pick(
        "strategy",
        control.strategies.iter().map(|s| s.name.as_str()).collect(),
        &args.strategy,
    )?;
    let entry = &control.scenarios[sc];
    let strategy = control.strategies[st].clone();
    let loop_settings = control.loop_for(&model);
    let top_hz = super::band::time_domain_top_hz(&model, "bench control")?;
    let structure = super::structure::build(
        &model,
        match entry.scenario.structure {
            Some(scenario::StructuralChoice::Fem) => super::structure::TimeModel::Fem,
            _ => super::structure::TimeModel::Modal,
        },
        top_hz,
        12,
    )?;
    let at = control.at(entry.place);
    let drive = scenario::resolve_drive(&model, &entry.scenario)
        .map_err(|e| InputError(format!("{at}: {e}")))?;
    let setup = scenario::setup(
        &model,
        structure.as_ref(),
        &entry.scenario,
        drive,
        &model.sensors[sensors[reference]].kind,
    )
    .map_err(|e| InputError(format!("{at}: {e}")))?;
    let (dt_s, record_every) = tordyn_core::control::runs::steps(
        &entry.scenario,
        &loop_settings,
        control.metrics.record_hz,
        top_hz,
    );
    let case = runs::Case {
        factor: 1.0,
        model: &model,
        structure,
        scenario: &entry.scenario,
        setup,
        loop_settings,
        dt_s,
        record_every,
    };
    let (times, done) = timed(args.repeat, || {
        match runs::run(0, &case, &strategy, &control, None) {
            Ok(d) => Ok(d),
            Err(runs::Failure::Input(m)) => Err(InputError(m).into()),
            Err(runs::Failure::Numerical(m)) => Err(anyhow::anyhow!(m)),
        }
    })?;
    let rows = runs::rows(&case, &done, &sensors, control.metrics.threshold_nm);
    let mut wall = times.wall.clone();
    let per_simulated_s = median(&mut wall) / entry.scenario.duration_s;
    Ok((
        times,
        json!({
            "scenario": entry.scenario.name, "strategy": strategy.name, "kind": strategy.kind,
            "sampling_hz": args.sampling_hz, "dt_s": dt_s, "steps": done.history.history.steps,
            "simulated_s": entry.scenario.duration_s,
            "wall_per_simulated_s": per_simulated_s,
            "metrics": rows,
        }),
    ))
}
