//! The rig's per-frame paths allocate nothing (issue 14 item 1): the server's (a measurement
//! frame decoded, the heaviest strategy run, the answer encoded, logged and kept for the
//! monitors) and the simulator's side of a lock-step run over TCP, counted by a global
//! allocator (its own test binary: the allocator would count every other test's work too).

#[path = "../../tordyn-core/tests/counting/mod.rs"]
mod counting;
// The closed-loop tests' lab rig, shared with tordyn-core's tests rather than copied.
#[path = "../../tordyn-core/tests/loop_rig/mod.rs"]
mod loop_rig;
mod rig_common;

use counting::counted;

#[test]
fn the_servers_per_frame_path_allocates_nothing() {
    // Issue 14 item 1: a measurement frame decoded, the heaviest strategy (clipped-optimal:
    // Kalman filter and LQR) run, the answer encoded, the exchange logged to a file and kept
    // for the monitoring page, the monitor frame encoded: 200 frames after 20 of warm-up.
    use tordyn_rig::frames::{
        encode_measurement, encode_monitor, encode_setpoint, Exchange, MeasurementHead,
    };
    use tordyn_rig::log::{ExchangeRow, FrameLog};
    use tordyn_rig::monitor::Snapshot;
    let model = rig_common::rig_with_speeds();
    let mut session = rig_common::session(&model, "clipped-optimal", 0.0);
    let accept = session.accept().clone();
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("no-alloc-frames.csv");
    let log = FrameLog::create(&path, &accept).unwrap();
    let mut snapshot = Snapshot::new(&accept);
    let hello = tordyn_rig::frames::Hello {
        version: tordyn_rig::protocol::VERSION,
        role: tordyn_rig::protocol::Role::Control,
        sampling_period_s: 1e-3,
        token: Vec::new(),
        sensors: accept.sensors.clone(),
        dampers: accept.dampers.clone(),
    };
    session.begin(&hello);
    let frames: Vec<Vec<u8>> = (0..220u64)
        .map(|k| {
            let t = k as f64 * 1e-3;
            let v = [
                3.0 * (340.0 * t).sin(),
                2.0 * (340.0 * t).cos(),
                150.0 + (340.0 * t).sin(),
                150.0,
            ];
            let mut buf = vec![0u8; 512];
            let n = encode_measurement(
                &mut buf,
                MeasurementHead { seq: k, time_s: t },
                &v,
                &[true; 4],
                &[0.1, 0.2],
            )
            .unwrap();
            buf[4..n].to_vec()
        })
        .collect();
    let mut out = [0u8; 1024];
    let mut mon = [0u8; 1024];
    let mut one = |frame: &[u8], session: &mut tordyn_rig::session::Session| {
        let (seq, status) = session.measurement(frame).unwrap();
        encode_setpoint(
            &mut out,
            seq,
            status,
            session.setpoints_a(),
            session.diagnostics(),
        )
        .unwrap();
        log.exchange(&ExchangeRow {
            connection: 1,
            seq,
            time_s: session.last_time_s(),
            status,
            service_ns: 1000,
            values: session.values(),
            valid: session.valid(),
            coil_a: session.coil_a(),
            setpoints_a: session.setpoints_a(),
            diagnostics: session.diagnostics(),
        });
        let x = Exchange {
            seq,
            time_s: session.last_time_s(),
            status,
            service_ns: 1000,
            values: session.values(),
            coil_a: session.coil_a(),
            setpoints_a: session.setpoints_a(),
        };
        snapshot.record(&x);
        encode_monitor(&mut mon, &x).unwrap();
    };
    for f in &frames[..20] {
        one(f, &mut session);
    }
    let ((), count) = counted(|| {
        for f in &frames[20..] {
            one(f, &mut session);
        }
    });
    assert_eq!(
        count, 0,
        "the server's per-frame path allocated {count} times in 200 frames"
    );
    // The strategy did work: its set-points moved.
    assert!(
        session.setpoints_a().iter().any(|i| *i > 0.0)
            || session.diagnostics().iter().any(|d| *d != 0.0)
    );
}

#[test]
fn a_lock_step_run_over_tcp_allocates_nothing_per_sample() {
    // The simulator's side: runs of 0.1 s and of 0.2 s (100 more samples sent, answered,
    // decoded and applied through a socket) against the same runs in process. On-off: both
    // differences are zero. Clipped-optimal: the in-process run itself allocates per sample
    // (its continuously varying currents; the integrator's, not the link's), and the TCP run
    // allocates exactly as much: the link adds nothing.
    let model = rig_common::rig_with_speeds();
    let s = rig_common::structure(&model);
    let settings = rig_common::loop_settings();
    for name in ["on-off", "clipped-optimal"] {
        let server = rig_common::serve(rig_common::session(&model, name, 0.0));
        let addr = server.addr().to_string();
        let (e, drives, start) = rig_common::case(&model, &s, false, 2.5, rig_common::F1_HZ);
        let tcp = |duration_s: f64| {
            let mut c = tordyn_rig::client::RemoteController::connect(
                &addr,
                &model,
                &settings,
                rig_common::DT_S,
                Default::default(),
            )
            .unwrap();
            let options = rig_common::options(rig_common::DT_S, duration_s, start);
            let (h, count) = counted(|| {
                tordyn_core::integration::simulate_with_controller(
                    &model, &s, &e, &drives, &options, &settings, &mut c,
                )
            });
            assert_eq!(c.report().on_time as usize, h.unwrap().sample_time_s.len());
            count
        };
        let local = |duration_s: f64| {
            let mut st = rig_common::strategy(&model, &settings, name);
            let options = rig_common::options(rig_common::DT_S, duration_s, start);
            counted(|| {
                tordyn_core::integration::simulate_controlled(
                    &model,
                    &s,
                    &e,
                    &drives,
                    &options,
                    &settings,
                    st.as_mut(),
                )
            })
            .1
        };
        let tcp_more = tcp(0.2) as i64 - tcp(0.1) as i64;
        let local_more = local(0.2) as i64 - local(0.1) as i64;
        assert_eq!(
            tcp_more, local_more,
            "{name}: 100 more samples over TCP allocated {tcp_more} times, in process {local_more}"
        );
        if name == "on-off" {
            assert_eq!(tcp_more, 0);
        }
        server.stop();
    }
}
