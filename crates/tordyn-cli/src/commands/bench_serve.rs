//! `tordyn bench serve MODEL --control FILE` (issue 14 item 7): the round trip of
//! `tordyn serve`'s protocol over loopback, paced at each sampling rate, and a real-time run of
//! the simulator as the rig. The server runs in this process on its own threads (the same
//! code as `tordyn serve`); the client is the simulator's remote controller.

use serde_json::json;
use tordyn_core::control::strategy::Sample;
use tordyn_core::control::{registry, Controller};
use tordyn_core::integration::{SimOptions, Start};
use tordyn_core::model::SensorKind;
use tordyn_core::Model;
use tordyn_rig::client::{Mode, RemoteController, RemoteSettings};
use tordyn_rig::server::{Server, ServerConfig};
use tordyn_rig::session::Session;

use super::bench::BenchArgs;
use super::structure::{build, dynamic_loads, file_load, TimeModel};
use crate::InputError;

pub fn run(args: &BenchArgs, model: &Model) -> anyhow::Result<()> {
    let path = args
        .control
        .as_ref()
        .ok_or_else(|| InputError("bench serve needs --control FILE".into()))?;
    let control = super::control::load_control(path)?;
    let model = control.model_with_sensors(model).map_err(InputError)?;
    let entry = match &args.strategy {
        Some(n) => control.strategies.iter().find(|s| &s.name == n),
        None => control
            .strategies
            .iter()
            .find(|s| s.kind == "clipped-optimal")
            .or(control.strategies.last()),
    }
    .ok_or_else(|| InputError("--strategy: no such strategy in the control file".into()))?;
    let server_cpu = super::serve::processor("--server-cpu", args.server_cpu)?;
    // This thread is the client: the remote controller runs in it. It is pinned only while it
    // measures, after each server has started its threads: threads inherit their creator's
    // processors, and the server's would otherwise share the client's one core.
    let client_cpu = super::serve::processor("--client-cpu", args.client_cpu)?;
    let all_processors = match client_cpu {
        Some(_) => tordyn_rig::affinity::allowed_processors().map_err(InputError)?,
        None => Vec::new(),
    };
    let pin_client = || -> anyhow::Result<()> {
        match client_cpu {
            Some(c) => Ok(tordyn_rig::affinity::pin_current_thread(c).map_err(InputError)?),
            None => Ok(()),
        }
    };
    let unpin_client = || -> anyhow::Result<()> {
        match client_cpu {
            Some(_) => Ok(tordyn_rig::affinity::set_current_thread(&all_processors)
                .map_err(|e| anyhow::anyhow!(e))?),
            None => Ok(()),
        }
    };
    let server_for = |rate: f64| -> anyhow::Result<(
        tordyn_rig::server::ServerHandle,
        tordyn_core::control::LoopSettings,
    )> {
        let mut settings = control.loop_for(&model);
        settings.sampling_hz = rate;
        let strategy =
            registry::build(entry, &model, &settings).map_err(|e| InputError(e.to_string()))?;
        let session =
            Session::new(&model, &settings, strategy, &control.serve, None).map_err(InputError)?;
        let mut config = ServerConfig::new("127.0.0.1:0".parse()?);
        config.silent_periods = 1_000_000;
        config.busy_poll = args.busy_poll;
        config.controller_cpu = server_cpu;
        let server = Server::bind(config, session, None).map_err(|e| anyhow::anyhow!(e))?;
        Ok((server.spawn(), settings))
    };
    let mut round_trips = Vec::new();
    for &rate in &args.rates {
        if !(rate > 0.0 && rate <= tordyn_core::control::sampled::MAX_SAMPLING_HZ) {
            return Err(InputError(format!("--rates {rate}: must lie in (0, 40000] Hz")).into());
        }
        let service = {
            let mut settings = control.loop_for(&model);
            settings.sampling_hz = rate;
            let strategy =
                registry::build(entry, &model, &settings).map_err(|e| InputError(e.to_string()))?;
            let session = Session::new(&model, &settings, strategy, &control.serve, None)
                .map_err(InputError)?;
            in_process_service(&model, &settings, session, args.frames)?
        };
        let (server, settings) = server_for(rate)?;
        pin_client()?;
        let period = 1.0 / rate;
        // Paced like the rig: each frame at its instant; an answer within 90 % of the period
        // is on time.
        let remote = RemoteSettings {
            mode: Mode::RealTime,
            deadline_s: Some(0.9 * period),
            ..RemoteSettings::default()
        };
        let mut c = RemoteController::connect(
            &server.addr().to_string(),
            &model,
            &settings,
            period,
            remote,
        )
        .map_err(|e| anyhow::anyhow!(e))?;
        let kinds = torque_sensors(&model, &settings);
        let (mut values, valid, coil) = (
            vec![0.0; kinds.len()],
            vec![true; kinds.len()],
            vec![0.0; model.dampers.len()],
        );
        let mut sp = vec![0.0; model.dampers.len()];
        let mut dg = vec![0.0; c.diagnostic_names().len()];
        let mut previous = vec![0.0; model.dampers.len()];
        let started = std::time::Instant::now();
        for k in 0..args.frames {
            let t = k as f64 * period;
            resonant_values(&kinds, t, &mut values);
            previous.copy_from_slice(&sp);
            let s = Sample {
                time_s: t,
                period_s: period,
                measured: &values,
                valid: &valid,
                coil_current_a: &coil,
                last_setpoint_a: &previous,
            };
            c.update(&s, &mut sp, &mut dg);
        }
        let r = c.report();
        round_trips.push(json!({
            "rate_hz": rate, "frames": r.samples, "wall_s": started.elapsed().as_secs_f64(),
            "in_process_service_us": service,
            "round_trip_us": r.latency, "missed_deadlines": r.missed_deadlines, "late": r.late,
            "simulation_overruns": r.simulation_overruns, "deadline_us": r.deadline_s * 1e6,
        }));
        drop(c);
        server.stop();
        unpin_client()?;
    }
    let mut realtime = serde_json::Value::Null;
    if args.realtime_s > 0.0 {
        let rate = *args.rates.last().unwrap_or(&10_000.0);
        let (server, mut settings) = server_for(rate)?;
        pin_client()?;
        let (_, _, f) = file_load(&model)
            .ok_or_else(|| InputError("the model has no harmonic [[load]]".into()))?;
        let top_hz = super::band::time_domain_top_hz(&model, "bench serve")?;
        let structure = build(&model, TimeModel::Modal, top_hz, 12)?;
        let excitation = dynamic_loads(&model, &args.model, None)?;
        let dt_s = tordyn_core::control::scenario::default_dt_s(rate, settings.delay_s, top_hz);
        settings.initial_current_a = vec![0.0; model.dampers.len()];
        let options = SimOptions {
            steady: None,
            dt_s,
            duration_s: args.realtime_s,
            record_every: ((1e-3 / dt_s).round() as usize).max(1),
            start: Start::Harmonic { frequency_hz: f },
            friction_nm: Vec::new(),
            viscous_nms_per_rad: Vec::new(),
            coupling: Default::default(),
        };
        let remote = RemoteSettings {
            mode: Mode::RealTime,
            ..RemoteSettings::default()
        };
        let started = std::time::Instant::now();
        let (_, r) = super::remote::run_remote(
            &server.addr().to_string(),
            &remote,
            &model,
            structure.as_ref(),
            &excitation,
            &[],
            &options,
            &settings,
        )?;
        realtime = json!({
            "rate_hz": rate, "duration_s": args.realtime_s, "wall_s": started.elapsed().as_secs_f64(),
            "dt_s": dt_s, "link": r,
        });
        server.stop();
    }
    println!(
        "{}",
        serde_json::to_string_pretty(&json!({
            "workload": "serve", "model": model.name, "strategy": entry.name, "busy_poll": args.busy_poll,
            "server_cpu": args.server_cpu, "client_cpu": args.client_cpu,
            "round_trips": round_trips, "realtime": realtime,
        }))?
    );
    Ok(())
}

/// The same resonant measurements as the round trips (a torque at the rig's first natural
/// frequency on every torque sensor, the shafts' speeds on the others) at instant `t_s`.
fn resonant_values(kinds: &[bool], t_s: f64, values: &mut [f64]) {
    let w = 2.0 * std::f64::consts::PI * 54.4 * t_s;
    for (v, torque) in values.iter_mut().zip(kinds) {
        *v = if *torque {
            5.0 * w.sin()
        } else {
            150.0 + 2.0 * w.cos()
        };
    }
}

/// Which loop sensors are torque-meters.
fn torque_sensors(model: &Model, settings: &tordyn_core::control::LoopSettings) -> Vec<bool> {
    settings
        .sensors
        .iter()
        .map(|n| {
            matches!(
                model.sensor(n).map(|s| s.kind),
                Some(SensorKind::Torque { .. })
            )
        })
        .collect()
}

/// The server's work per frame without the network: decode the measurement, run the
/// strategy, encode the answer, back to back over `frames` frames on this thread; exact
/// p50/p99/p99.9/max, us. What the round trip adds to it is the sockets and the scheduler.
fn in_process_service(
    model: &Model,
    settings: &tordyn_core::control::LoopSettings,
    mut session: Session,
    frames: u64,
) -> anyhow::Result<serde_json::Value> {
    use tordyn_rig::frames::{encode_measurement, encode_setpoint, Hello, MeasurementHead};
    let accept = session.accept().clone();
    session.begin(&Hello {
        version: tordyn_rig::protocol::VERSION,
        role: tordyn_rig::protocol::Role::Control,
        sampling_period_s: accept.sampling_period_s,
        token: Vec::new(),
        sensors: accept.sensors.clone(),
        dampers: accept.dampers.clone(),
    });
    let kinds = torque_sensors(model, settings);
    let (mut values, valid, coil) = (
        vec![0.0; kinds.len()],
        vec![true; kinds.len()],
        vec![0.0; model.dampers.len()],
    );
    let (mut frame, mut answer) = (vec![0u8; 8192], vec![0u8; 8192]);
    let mut ns = Vec::with_capacity(frames as usize);
    for k in 0..frames {
        let t = k as f64 * accept.sampling_period_s;
        resonant_values(&kinds, t, &mut values);
        let head = MeasurementHead { seq: k, time_s: t };
        let n = encode_measurement(&mut frame, head, &values, &valid, &coil)
            .map_err(|e| anyhow::anyhow!(e))?;
        let started = std::time::Instant::now();
        let (seq, status) = session
            .measurement(&frame[4..n])
            .map_err(|e| anyhow::anyhow!(e))?;
        encode_setpoint(
            &mut answer,
            seq,
            status,
            session.setpoints_a(),
            session.diagnostics(),
        )
        .map_err(|e| anyhow::anyhow!(e))?;
        ns.push(started.elapsed().as_nanos() as u64);
    }
    ns.sort_unstable();
    let q = |p: f64| {
        let k = ((p * ns.len() as f64).ceil() as usize).clamp(1, ns.len()) - 1;
        ns[k] as f64 / 1000.0
    };
    Ok(
        json!({"frames": frames, "p50_us": q(0.5), "p99_us": q(0.99), "p999_us": q(0.999),
              "max_us": q(1.0)}),
    )
}
