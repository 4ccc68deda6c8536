//! `--controller tcp://HOST:PORT` of `tordyn simulate` and `tordyn control` (issue 14 item 3):
//! the simulator as the rig of a `tordyn serve`, lock-step or in real time.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use tordyn_core::control::sampled::LoopSettings;
use tordyn_core::damper::Characteristic;
use tordyn_core::integration::{
    simulate_with_controller, ControlledHistory, Drive, Excitation, LinearStructure, SimError,
    SimOptions, Start,
};
use tordyn_core::Model;
use tordyn_rig::client::{LatePolicy, Mode, RemoteController, RemoteReport, RemoteSettings};

use crate::output::plot::chart::{self, Axes, Series};
use crate::output::{self, OutputFile};
use crate::InputError;

/// `--controller-mode`.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum ModeArg {
    /// The simulation waits for every answer (deterministic: the in-process run bit for bit).
    LockStep,
    /// Paced to the wall clock; an answer later than the deadline is applied late or dropped.
    RealTime,
}

/// `--late`.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum LateArg {
    /// A late answer replaces the safe current at the next sample that misses too.
    Apply,
    /// A late answer is dropped.
    Drop,
}

/// The remote controller's flags.
#[derive(Args, Clone, Debug)]
pub struct RemoteArgs {
    /// Take the set-points from a `tordyn serve` at tcp://HOST:PORT instead of in process.
    #[arg(long, value_name = "tcp://HOST:PORT")]
    pub controller: Option<String>,
    /// How the simulation keeps time with the controller.
    #[arg(long, value_enum, default_value_t = ModeArg::LockStep, requires = "controller")]
    pub controller_mode: ModeArg,
    /// Real time: deadline of an answer after its measurement leaves, us [default: half the
    /// sampling period].
    #[arg(long, value_name = "US", requires = "controller")]
    pub deadline_us: Option<f64>,
    /// Real time: what becomes of an answer later than its deadline.
    #[arg(long, value_enum, default_value_t = LateArg::Drop, requires = "controller")]
    pub late: LateArg,
    /// Current of every damper without an answer (deadline missed, link lost), A.
    #[arg(long, default_value_t = 0.0, value_name = "A", requires = "controller")]
    pub safe_current: f64,
    /// The server's shared secret (shows in `ps`: prefer --token-file or TORDYN_TOKEN).
    #[arg(
        long,
        value_name = "T",
        requires = "controller",
        conflicts_with = "token_file"
    )]
    pub token: Option<String>,
    /// The server's shared secret from the first line of this file.
    #[arg(long, value_name = "FILE", requires = "controller")]
    pub token_file: Option<std::path::PathBuf>,
}

impl RemoteArgs {
    /// `HOST:PORT` of `--controller` (an input error unless it is `tcp://HOST:PORT`).
    pub fn address(&self) -> anyhow::Result<Option<String>> {
        let Some(c) = &self.controller else {
            return Ok(None);
        };
        let a = c
            .strip_prefix("tcp://")
            .filter(|a| !a.is_empty())
            .ok_or_else(|| InputError(format!("--controller {c}: expected tcp://HOST:PORT")))?;
        Ok(Some(a.to_string()))
    }

    /// The client's settings, checked against `model` (the safe current admissible).
    pub fn settings(&self, model: &Model) -> anyhow::Result<RemoteSettings> {
        for d in &model.dampers {
            let max = Characteristic::new(&model.characteristics[d.characteristic])
                .max_admissible_current_a();
            if !(self.safe_current >= 0.0 && self.safe_current <= max) {
                return Err(InputError(format!(
                    "--safe-current {} A is outside [0, {max}] A of damper `{}`",
                    self.safe_current, d.name
                ))
                .into());
            }
        }
        if let Some(d) = self.deadline_us {
            if !(d.is_finite() && d > 0.0) {
                return Err(InputError(format!("--deadline-us {d}: must be > 0")).into());
            }
        }
        Ok(RemoteSettings {
            mode: match self.controller_mode {
                ModeArg::LockStep => Mode::LockStep,
                ModeArg::RealTime => Mode::RealTime,
            },
            late: match self.late {
                LateArg::Apply => LatePolicy::Apply,
                LateArg::Drop => LatePolicy::Drop,
            },
            deadline_s: self.deadline_us.map(|d| d * 1e-6),
            safe_current_a: self.safe_current,
            token: super::token::resolve(self.token.as_deref(), self.token_file.as_ref())?
                .unwrap_or_default(),
            ..RemoteSettings::default()
        })
    }
}

/// One run against the remote controller: its history and the link's report.
#[allow(clippy::too_many_arguments)]
pub fn run_remote(
    address: &str,
    remote: &RemoteSettings,
    model: &Model,
    structure: &dyn LinearStructure,
    excitations: &[Excitation],
    drives: &[Drive],
    options: &SimOptions,
    settings: &LoopSettings,
) -> anyhow::Result<(ControlledHistory, RemoteReport)> {
    let mut c = RemoteController::connect(address, model, settings, options.dt_s, remote.clone())
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let h = simulate_with_controller(
        model,
        structure,
        excitations,
        drives,
        options,
        settings,
        &mut c,
    )
    .map_err(|e| match e {
        SimError::Settings(m) => anyhow::Error::new(InputError(m)),
        e => anyhow::Error::new(e),
    })?;
    Ok((h, c.report()))
}

/// `tordyn simulate MODEL --controller ...`: the model's load on the train, the set-points
/// from the server; simulate.csv/json/svg in `out`.
#[allow(clippy::too_many_arguments)]
pub fn simulate(
    load: &str,
    model: &Model,
    args: &RemoteArgs,
    control: Option<&PathBuf>,
    structure: &dyn LinearStructure,
    excitations: &[Excitation],
    drives: &[Drive],
    start: Start,
    duration_s: f64,
    initial_current_a: f64,
    out: Option<&std::path::Path>,
    json_only: bool,
) -> anyhow::Result<()> {
    let Some(address) = args.address()? else {
        return Ok(());
    };
    let remote = args.settings(model)?;
    // The loop: the control file's, or every model sensor at 1 kHz.
    let (model, mut settings) = match control {
        Some(path) => {
            let c = super::control::load_control(path)?;
            let m = c.model_with_sensors(model).map_err(InputError)?;
            let s = c.loop_for(&m);
            (m, s)
        }
        None => (
            model.clone(),
            LoopSettings {
                sensors: model.sensors.iter().map(|s| s.name.clone()).collect(),
                ..LoopSettings::default()
            },
        ),
    };
    if settings.initial_current_a.is_empty() {
        settings.initial_current_a = vec![initial_current_a; model.dampers.len()];
    }
    let top_hz = super::band::time_domain_top_hz(&model, "simulate --controller")?;
    let dt_s = tordyn_core::control::scenario::default_dt_s(
        settings.sampling_hz,
        settings.delay_s,
        top_hz,
    );
    let options = SimOptions {
        steady: None,
        dt_s,
        duration_s,
        record_every: 1,
        start,
        friction_nm: Vec::new(),
        viscous_nms_per_rad: Vec::new(),
        coupling: Default::default(),
    };
    tordyn_core::limits::check(
        "the time steps of the run",
        duration_s / dt_s,
        tordyn_core::limits::MAX_TIME_STEPS as f64,
        "shorten --duration",
    )
    .map_err(|e| InputError(e.to_string()))?;
    let (h, report) = run_remote(
        &address,
        &remote,
        &model,
        structure,
        excitations,
        drives,
        &options,
        &settings,
    )?;
    let csv = history_csv(&h)?;
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "model": model.name, "controller": args.controller, "strategy": h.strategy,
        "sampling_hz": settings.sampling_hz, "dt_s": dt_s, "duration_s": duration_s,
        "link": report, "energy": h.history.energy, "switches": h.switches,
    }))?;
    let svg = figure(&model.name, &h, &report)?;
    let files = [
        OutputFile::new("simulate.csv", csv),
        OutputFile::new("simulate.json", json.clone()),
        OutputFile::new("simulate.svg", svg),
    ];
    if output::deliver(out, &files, json_only.then_some(json.as_str()))? {
        // The plain run's header, then the link's statistics.
        println!(
            "{load}, {duration_s} s, dt {dt_s:.3e} s; set-points from {} ({})",
            args.controller.as_deref().unwrap_or("?"),
            remote.mode.name()
        );
        print_report(&report);
        output::say_wrote("simulate.csv, simulate.json, simulate.svg", out);
    }
    if let Some(t) = report.disconnected_at_s {
        return Err(crate::LinkLost(format!(
            "the link to the controller {} was lost at t = {t} s ({}); the run went on from \
             there on the safe current{}",
            args.controller.as_deref().unwrap_or("?"),
            report.disconnect_reason.as_deref().unwrap_or("?"),
            out.map_or(String::new(), |o| format!(" (written to {})", o.display()))
        ))
        .into());
    }
    Ok(())
}

/// The link's counts on stdout.
pub fn print_report(r: &RemoteReport) {
    println!(
        "controller `{}` ({}): {} samples, {} on time, {} late ({} applied), {} missed deadlines, {} on the safe current, {} safe answers of the server; round trip p50 {:.1} us, p99 {:.1} us, max {:.1} us{}",
        r.strategy, r.mode.name(), r.samples, r.on_time, r.late, r.late_applied, r.missed_deadlines, r.safe_samples,
        r.server_safe_answers, r.latency.p50_us, r.latency.p99_us, r.latency.max_us,
        r.disconnected_at_s.map_or(String::new(), |t| format!(
            "; link lost at t = {t} s ({}), finished on the safe current",
            r.disconnect_reason.as_deref().unwrap_or("?")
        ))
    );
}

/// Time, every sensor, and per damper its command, coil current and slip.
pub fn history_csv(h: &ControlledHistory) -> anyhow::Result<String> {
    let t = &h.history;
    output::csv_string(|w| {
        let mut header = vec!["time_s".to_string()];
        header.extend(t.sensors.iter().map(|s| s.0.clone()));
        for k in 0..h.setpoint_a.len() {
            header.extend([
                format!("command_{k}_a"),
                format!("coil_{k}_a"),
                format!("slip_{k}_rad_s"),
            ]);
        }
        w.write_record(&header)?;
        let mut f = output::Fields::default();
        for j in 0..t.time_s.len() {
            f.number(w, t.time_s[j])?;
            for (_, y) in &t.sensors {
                f.number(w, y[j])?;
            }
            for k in 0..h.setpoint_a.len() {
                f.number(w, h.setpoint_a[k][j])?;
                f.number(w, t.coil_current_a[k][j])?;
                f.number(w, t.slip_rad_s[k][j])?;
            }
            f.end(w)?;
        }
        Ok(())
    })
}

fn figure(model: &str, h: &ControlledHistory, r: &RemoteReport) -> anyhow::Result<String> {
    let t = &h.history;
    let torques: Vec<Series> = t
        .sensors
        .iter()
        .map(|(n, y)| {
            Series::line(
                n.clone(),
                t.time_s.iter().copied().zip(y.iter().copied()).collect(),
            )
        })
        .collect();
    let mut currents = Vec::new();
    for k in 0..h.setpoint_a.len() {
        let pts = |y: &[f64]| t.time_s.iter().copied().zip(y.iter().copied()).collect();
        currents.push(Series::line(format!("command {k}"), pts(&h.setpoint_a[k])));
        let mut coil = Series::line(format!("coil current {k}"), pts(&t.coil_current_a[k]));
        coil.dashed = true;
        currents.push(coil);
    }
    let panels = vec![
        (
            Axes::new(
                format!(
                    "{model}: sensors, strategy {} over TCP ({})",
                    h.strategy,
                    r.mode.name()
                ),
                "Time [s]",
                "Sensor value [N m, rad/s]",
            ),
            torques,
        ),
        (
            Axes::new("Damper currents", "Time [s]", "Current [A]"),
            currents,
        ),
    ];
    chart::svg((1000, 760), 1, &panels)
}
