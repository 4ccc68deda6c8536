//! Shared pieces of the TCP rig tests: the lab rig's loop, a server on a free loopback port
//! running a strategy of the closed-loop code, runs in process and over TCP (the including
//! test declares `mod loop_rig;`, tordyn-core's tests/loop_rig, beside `mod rig_common;`).
#![allow(dead_code)]

use std::time::Duration;

pub use crate::loop_rig::{case, options, rig_with_speeds, F1_HZ};
use tordyn_core::control::file::ServeSection;
use tordyn_core::control::{
    ClippedOptimal, ClippedOptimalSettings, LoopSettings, Measurement, OnOff, OnOffSettings,
    Strategy,
};
use tordyn_core::integration::modal::ModalStructure;
use tordyn_core::integration::{
    simulate_controlled, simulate_with_controller, ControlledHistory, LinearStructure,
};
use tordyn_core::modal::reduced::ModalModel;
use tordyn_core::Model;
use tordyn_rig::client::{RemoteController, RemoteReport, RemoteSettings};
use tordyn_rig::server::{Server, ServerConfig, ServerHandle};
use tordyn_rig::session::Session;

/// Integration step of the runs, s (10 per 1 kHz sample).
pub const DT_S: f64 = 1e-4;

/// The loop: both torque-meters (noisy, filtered) and the dampers' shaft speeds, 1 kHz, a
/// delay of two steps.
pub fn loop_settings() -> LoopSettings {
    let sensors: Vec<String> = [
        "torque-meter-I",
        "torque-meter-II",
        "speed-damper-1",
        "speed-damper-2",
    ]
    .map(String::from)
    .to_vec();
    let mut measurement = vec![Measurement::default(); sensors.len()];
    measurement[1] = Measurement {
        noise_std: 0.01,
        quantization_step: 1e-3,
        anti_alias_time_constant_s: 4e-4,
    };
    LoopSettings {
        sensors,
        measurement,
        seed: 7,
        delay_s: 2e-4,
        ..LoopSettings::default()
    }
}

/// A strategy by name: `clipped-optimal` (the heaviest: Kalman filter and LQR) or `on-off`.
pub fn strategy(model: &Model, settings: &LoopSettings, name: &str) -> Box<dyn Strategy> {
    match name {
        "clipped-optimal" => Box::new(
            ClippedOptimal::new(model, settings, ClippedOptimalSettings::default()).unwrap(),
        ),
        _ => Box::new(
            OnOff::new(
                model,
                settings,
                OnOffSettings {
                    speed_sensors: vec!["speed-damper-1".into(), "speed-damper-2".into()],
                    ..OnOffSettings::default()
                },
            )
            .unwrap(),
        ),
    }
}

/// The fail-safe of the tests: `safe_a` on every damper, 10 silent periods, no ranges.
pub fn serve_section(settings: &LoopSettings, safe_a: f64) -> ServeSection {
    ServeSection {
        safe_current_a: safe_a,
        silent_periods: 10,
        ranges: vec![(f64::NEG_INFINITY, f64::INFINITY); settings.sensors.len()],
        open_loop_optimum: false,
        safe_current_at: None,
    }
}

/// A session of `name` with safe current `safe_a`.
pub fn session(model: &Model, name: &str, safe_a: f64) -> Session {
    let settings = loop_settings();
    Session::new(
        model,
        &settings,
        strategy(model, &settings, name),
        &serve_section(&settings, safe_a),
        None,
    )
    .unwrap()
}

/// A server of `session` on a free loopback port, with short limits for the tests.
pub fn serve(session: Session) -> ServerHandle {
    serve_with(session, false)
}

/// [`serve`], the controlling connection polled without sleeping when `busy_poll`.
pub fn serve_with(session: Session, busy_poll: bool) -> ServerHandle {
    let mut config = ServerConfig::new("127.0.0.1:0".parse().unwrap());
    config.busy_poll = busy_poll;
    config.frame_limit = Duration::from_millis(200);
    config.hello_limit = Duration::from_millis(500);
    config.max_connections = 32;
    Server::bind(config, session, None).unwrap().spawn()
}

/// The modal structure of the rig (the modes up to 150 Hz, as the closed-loop tests).
pub fn structure(model: &Model) -> ModalStructure<'_> {
    ModalStructure::new(ModalModel::for_band(model, 150.0, 1.5, 12).unwrap())
}

/// A resonant run of `duration_s` in process.
pub fn in_process(
    model: &Model,
    s: &dyn LinearStructure,
    name: &str,
    duration_s: f64,
) -> ControlledHistory {
    let settings = loop_settings();
    let mut st = strategy(model, &settings, name);
    let (e, drives, start) = case(model, s, false, 2.5, F1_HZ);
    simulate_controlled(
        model,
        s,
        &e,
        &drives,
        &options(DT_S, duration_s, start),
        &settings,
        st.as_mut(),
    )
    .unwrap()
}

/// The same run with the set-points from the server at `addr`.
pub fn over_tcp(
    model: &Model,
    s: &dyn LinearStructure,
    addr: &str,
    duration_s: f64,
    remote: RemoteSettings,
) -> (ControlledHistory, RemoteReport) {
    let settings = loop_settings();
    let mut c = RemoteController::connect(addr, model, &settings, DT_S, remote).unwrap();
    let (e, drives, start) = case(model, s, false, 2.5, F1_HZ);
    let h = simulate_with_controller(
        model,
        s,
        &e,
        &drives,
        &options(DT_S, duration_s, start),
        &settings,
        &mut c,
    )
    .unwrap();
    (h, c.report())
}
