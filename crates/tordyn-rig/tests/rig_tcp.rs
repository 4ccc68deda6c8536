//! The simulator as the rig against `tordyn serve`'s server over loopback TCP (issue 14
//! item 6): a lock-step run over TCP is the in-process closed-loop run bit for bit (whole
//! histories compared), also while other clients send the server garbage; a server that dies
//! mid-run leaves the simulator on the safe current from the very sample it died at; a
//! non-loopback bind without a token is refused; a wrong token is refused.

// The closed-loop tests' lab rig, shared with tordyn-core's tests rather than copied.
#[path = "../../tordyn-core/tests/loop_rig/mod.rs"]
mod loop_rig;
mod rig_common;

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use rig_common::*;
use tordyn_rig::client::{Mode, RemoteSettings};
use tordyn_rig::frames::Hello;
use tordyn_rig::protocol::{Role, VERSION};
use tordyn_rig::server::{check_bind, Server, ServerConfig};

#[test]
fn lock_step_over_tcp_is_the_in_process_run_bit_for_bit() {
    let model = rig_with_speeds();
    let s = structure(&model);
    // The busy-polled server (`serve --busy-poll`) reads the same frames without sleeping:
    // the same answers.
    for (name, busy_poll) in [
        ("clipped-optimal", false),
        ("on-off", false),
        ("clipped-optimal", true),
    ] {
        let expected = in_process(&model, &s, name, 0.3);
        let server = serve_with(session(&model, name, 0.0), busy_poll);
        let (got, report) = over_tcp(
            &model,
            &s,
            &server.addr().to_string(),
            0.3,
            RemoteSettings::default(),
        );
        // Whole histories: every recorded signal, command, measurement, diagnostic, count.
        assert_eq!(got, expected, "{name}, busy poll {busy_poll}");
        assert_eq!(report.samples, expected.sample_time_s.len() as u64);
        assert_eq!(report.on_time, report.samples);
        assert_eq!(
            (report.safe_samples, report.late, report.disconnected_at_s),
            (0, 0, None)
        );
        // The strategy acted (the comparison is not one of two idle runs).
        let moved = expected.setpoint_a[0].iter().any(|i| *i > 0.05);
        assert!(moved, "{name} never commanded a current");
        server.stop();
    }
}

#[test]
fn non_loopback_bind_without_token_is_refused() {
    let any = "0.0.0.0:0".parse().unwrap();
    let err = check_bind(&any, None).unwrap_err();
    assert!(err.contains("--token"), "{err}");
    assert!(check_bind(&any, Some(b"")).is_err());
    assert!(check_bind(&any, Some(b"secret")).is_ok());
    assert!(check_bind(&"127.0.0.1:0".parse().unwrap(), None).is_ok());
    let model = rig_with_speeds();
    let config = ServerConfig::new(any);
    assert!(Server::bind(config, session(&model, "on-off", 0.0), None).is_err());
}

#[test]
fn a_wrong_token_is_refused_and_the_right_one_served() {
    let model = rig_with_speeds();
    let settings = loop_settings();
    let sess = tordyn_rig::session::Session::new(
        &model,
        &settings,
        strategy(&model, &settings, "on-off"),
        &serve_section(&settings, 0.0),
        Some(b"s3cret".to_vec()),
    )
    .unwrap();
    let server = serve(sess);
    let addr = server.addr().to_string();
    for (token, ok) in [
        (&b""[..], false),
        (b"s3creT", false),
        (b"s3cret-", false),
        (b"s3cret", true),
    ] {
        let remote = RemoteSettings {
            token: token.to_vec(),
            ..RemoteSettings::default()
        };
        let r =
            tordyn_rig::client::RemoteController::connect(&addr, &model, &settings, DT_S, remote);
        match r {
            Ok(_) => assert!(ok, "token {token:?} accepted"),
            Err(e) => {
                assert!(!ok, "token {token:?} refused: {e}");
                assert!(e.contains("token"), "{e}");
            }
        }
    }
    server.stop();
}

/// A fake server: answers `answer` exchanges with the real session, each after `delay`, then
/// drops the link.
fn fake_server(
    model: &tordyn_core::Model,
    answer: usize,
    delay: Duration,
    safe_a: f64,
) -> (String, std::thread::JoinHandle<()>) {
    use tordyn_rig::frames::encode_setpoint;
    use tordyn_rig::io::{FrameReader, ReadOutcome};
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    let mut sess = session(model, "clipped-optimal", safe_a);
    let t = std::thread::spawn(move || {
        let (mut stream, _) = listener.accept().unwrap();
        let mut reader = FrameReader::new(Duration::from_secs(5));
        assert_eq!(reader.read(&mut stream, None).unwrap(), ReadOutcome::Frame);
        let hello = Hello::decode(reader.frame()).unwrap();
        let mut out = vec![0u8; 9000];
        let n = sess.accept().encode(&mut out).unwrap();
        stream.write_all(&out[..n]).unwrap();
        sess.begin(&hello);
        for _ in 0..answer {
            let Ok(ReadOutcome::Frame) = reader.read(&mut stream, None) else {
                return;
            };
            let (seq, status) = sess.measurement(reader.frame()).unwrap();
            std::thread::sleep(delay);
            let n = encode_setpoint(
                &mut out,
                seq,
                status,
                sess.setpoints_a(),
                sess.diagnostics(),
            )
            .unwrap();
            if stream.write_all(&out[..n]).is_err() {
                return;
            }
        }
        // Read the next measurement and die without answering it.
        let _ = reader.read(&mut stream, None);
    });
    (addr, t)
}

#[test]
fn a_server_dying_mid_run_leaves_the_run_on_the_safe_current_from_that_sample() {
    let model = rig_with_speeds();
    let s = structure(&model);
    let safe_a = 0.3;
    let answered = 120;
    let (addr, t) = fake_server(&model, answered, Duration::ZERO, safe_a);
    let remote = RemoteSettings {
        safe_current_a: safe_a,
        ..RemoteSettings::default()
    };
    let (h, report) = over_tcp(&model, &s, &addr, 0.3, remote);
    t.join().unwrap();
    let period = 1e-3;
    // Finished: the whole 0.3 s were simulated.
    assert!((h.history.time_s.last().unwrap() - 0.3).abs() < 1e-9);
    let lost = report.disconnected_at_s.expect("the loss is reported");
    let last = report.last_answer_s.unwrap();
    // The sample after the last answer found the link lost: within one period.
    assert!(
        (lost - h.sample_time_s[answered]).abs() < 1e-12,
        "lost at {lost} s"
    );
    assert!(
        (lost - last - period).abs() < 1e-9,
        "last answer {last} s, lost {lost} s"
    );
    assert_eq!(report.on_time, answered as u64);
    assert_eq!(
        report.safe_samples,
        (h.sample_time_s.len() - answered) as u64
    );
    // From that sample (after the loop's delay of 2e-4 s) to the end the command is the safe
    // current on both dampers; before it, the in-process run's commands.
    let expected = in_process(&model, &s, "clipped-optimal", 0.3);
    let from = h
        .history
        .time_s
        .iter()
        .position(|t| *t >= lost + 2e-4 - 1e-12)
        .unwrap();
    for k in 0..2 {
        assert!(
            h.setpoint_a[k][from..].iter().all(|i| *i == safe_a),
            "damper {k}"
        );
        assert_eq!(
            h.setpoint_a[k][..from],
            expected.setpoint_a[k][..from],
            "damper {k}"
        );
    }
}

/// A client that sends `bytes` (in chunks of `chunk` with `pause` between) and reads what
/// comes back until the server closes; returns the bytes read.
fn garbage_client(addr: &str, bytes: Vec<u8>, chunk: usize, pause: Duration) -> Vec<u8> {
    let Ok(mut s) = TcpStream::connect(addr) else {
        return Vec::new();
    };
    let mut got = Vec::new();
    let mut buf = [0u8; 4096];
    for c in bytes.chunks(chunk.max(1)) {
        if s.write_all(c).is_err() {
            break;
        }
        if !pause.is_zero() {
            // A slow drip listens between its bytes and stops at the server's answer.
            s.set_read_timeout(Some(pause)).unwrap();
            match s.read(&mut buf) {
                Ok(0) => return got,
                Ok(n) => {
                    got.extend_from_slice(&buf[..n]);
                    break;
                }
                Err(_) => {}
            }
        }
    }
    s.set_read_timeout(Some(Duration::from_secs(3))).unwrap();
    let _ = s.read_to_end(&mut got);
    got
}

fn hello_bytes(model: &tordyn_core::Model, version: u16, period_s: f64) -> Vec<u8> {
    let settings = loop_settings();
    let hello = Hello {
        version,
        role: Role::Control,
        sampling_period_s: period_s,
        token: Vec::new(),
        sensors: tordyn_rig::session::sensor_decls(model, &settings).unwrap(),
        dampers: model.dampers.iter().map(|d| d.name.clone()).collect(),
    };
    let mut out = vec![0u8; 9000];
    let n = hello.encode(&mut out).unwrap();
    out.truncate(n);
    out
}

#[test]
fn garbage_from_other_clients_never_disturbs_the_controlling_one() {
    let model = rig_with_speeds();
    let s = structure(&model);
    let expected = in_process(&model, &s, "clipped-optimal", 0.3);
    let server = serve(session(&model, "clipped-optimal", 0.0));
    let addr = server.addr().to_string();
    let settings = loop_settings();
    let mut c = tordyn_rig::client::RemoteController::connect(
        &addr,
        &model,
        &settings,
        DT_S,
        RemoteSettings::default(),
    )
    .unwrap();
    // Seeded garbage (xorshift): random bytes, a huge length prefix, truncated frames, a
    // hello of another version, a slow drip, a second controller.
    let mut x: u64 = 0x9E3779B97F4A7C15;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    let good_hello = hello_bytes(&model, VERSION, 1e-3);
    let mut attacks: Vec<(Vec<u8>, usize, Duration)> = Vec::new();
    for k in 0..12 {
        let n = (next() % 3000) as usize + 1;
        attacks.push(((0..n).map(|_| next() as u8).collect(), 512, Duration::ZERO));
        if k % 3 == 0 {
            let cut = (next() as usize) % good_hello.len();
            attacks.push((good_hello[..cut].to_vec(), 1024, Duration::ZERO));
        }
    }
    attacks.push((u32::MAX.to_le_bytes().to_vec(), 4, Duration::ZERO));
    attacks.push((
        (1u32 << 20)
            .to_le_bytes()
            .iter()
            .chain(&[4u8; 64])
            .copied()
            .collect(),
        68,
        Duration::ZERO,
    ));
    attacks.push((hello_bytes(&model, VERSION + 1, 1e-3), 1024, Duration::ZERO));
    attacks.push((good_hello.clone(), 1024, Duration::ZERO));
    attacks.push((good_hello.clone(), 3, Duration::from_millis(40)));
    let start = Instant::now();
    let threads: Vec<_> = attacks
        .into_iter()
        .map(|(b, chunk, pause)| {
            let a = addr.clone();
            std::thread::spawn(move || garbage_client(&a, b, chunk, pause))
        })
        .collect();
    let (e, drives, st) = case(&model, &s, false, 2.5, F1_HZ);
    let got = tordyn_core::integration::simulate_with_controller(
        &model,
        &s,
        &e,
        &drives,
        &options(DT_S, 0.3, st),
        &settings,
        &mut c,
    )
    .unwrap();
    let answers: Vec<Vec<u8>> = threads.into_iter().map(|t| t.join().unwrap()).collect();
    assert_eq!(
        got, expected,
        "the controlling client's run changed under attack"
    );
    assert_eq!(c.report().on_time, expected.sample_time_s.len() as u64);
    // Every attacker was answered with an error or a refusal frame (type 6 or 3) and closed,
    // none served; the slow drip was cut by the frame limit (200 ms), not by the test.
    let mut errors = 0;
    for (k, a) in answers.iter().enumerate() {
        if a.len() >= 5 {
            assert!(
                matches!(a[4], 3 | 6),
                "attacker {k} got frame type {}",
                a[4]
            );
            errors += (a[4] == 6) as usize;
        }
    }
    // The last three: another version (error), a second controller (refused: busy), the
    // slow drip (error: truncated).
    let n = answers.len();
    assert_eq!(
        [answers[n - 3][4], answers[n - 2][4], answers[n - 1][4]],
        [6, 3, 6]
    );
    assert!(errors >= 12, "only {errors} error frames");
    assert!(start.elapsed() < Duration::from_secs(10));
    // The server still serves a new controller.
    drop(c);
    std::thread::sleep(Duration::from_millis(50));
    let (again, _) = over_tcp(&model, &s, &addr, 0.05, RemoteSettings::default());
    assert_eq!(
        again.history,
        in_process(&model, &s, "clipped-optimal", 0.05).history
    );
    server.stop();
}

#[test]
fn real_time_against_a_slow_controller_misses_and_falls_back() {
    // A controller that takes 3 ms per answer against the deadline of half a 1 ms period:
    // every sample misses and takes the safe current.
    let model = rig_with_speeds();
    let s = structure(&model);
    let (addr, t) = fake_server(&model, 1000, Duration::from_millis(3), 0.0);
    let remote = RemoteSettings {
        mode: Mode::RealTime,
        safe_current_a: 0.2,
        ..RemoteSettings::default()
    };
    let t0 = Instant::now();
    let (h, r) = over_tcp(&model, &s, &addr, 0.1, remote);
    t.join().unwrap();
    let wall = t0.elapsed().as_secs_f64();
    assert_eq!(r.samples, h.sample_time_s.len() as u64);
    assert_eq!(r.missed_deadlines, r.samples, "{r:?}");
    assert_eq!(r.on_time, 0);
    assert_eq!(r.safe_samples, r.samples);
    assert!(h.setpoint_a[0][10..].iter().all(|i| *i == 0.2));
    // Paced to the wall clock: 0.1 s of rig time took at least 0.1 s.
    assert!(wall >= 0.099, "{wall} s");
    // The same slow controller with late answers applied: each late answer that comes in
    // replaces the safe current at the next sample that misses (all do).
    let (addr, t) = fake_server(&model, 1000, Duration::from_millis(3), 0.0);
    let remote = RemoteSettings {
        mode: Mode::RealTime,
        late: tordyn_rig::client::LatePolicy::Apply,
        safe_current_a: 0.2,
        ..RemoteSettings::default()
    };
    let (h, r) = over_tcp(&model, &s, &addr, 0.1, remote);
    t.join().unwrap();
    assert_eq!(r.missed_deadlines, r.samples, "{r:?}");
    assert!(r.late_applied > 0 && r.late_applied <= r.late, "{r:?}");
    assert_eq!(r.safe_samples + r.late_applied, r.samples);
    // (From 1 ms on: before the first sample's command arrives the coils hold 0 A.)
    assert!(h.setpoint_a[0][10..].iter().any(|i| *i != 0.2));
    // The real server with the default deadline: whatever the machine's load, every sample
    // is accounted for once, and every answer read is timed once.
    let server = serve(session(&model, "clipped-optimal", 0.0));
    let remote = RemoteSettings {
        mode: Mode::RealTime,
        ..RemoteSettings::default()
    };
    let (h, r) = over_tcp(&model, &s, &server.addr().to_string(), 0.1, remote);
    assert_eq!(
        r.on_time + r.missed_deadlines,
        h.sample_time_s.len() as u64,
        "{r:?}"
    );
    assert_eq!(r.safe_samples, r.missed_deadlines);
    assert!(r.latency.count >= r.on_time && r.latency.count <= r.on_time + r.late);
    assert!(r.on_time > 0, "{r:?}");
    server.stop();
}
