//! The server's fail-safe over a real socket (issue 14 item 4): a silent client gets the safe
//! current with the status saying so after the configured periods; a NaN or out-of-range
//! reading gets the safe current for that sample and the strategy's answer again after it;
//! an out-of-order, a wrong-version or a malformed frame gets an error frame and that
//! connection alone is closed, the next client is served; one controller at a time; a safe
//! current per damper (the open-loop optimum's) is checked, commanded and reported.

// The closed-loop tests' lab rig, shared with tordyn-core's tests rather than copied.
#[path = "../../tordyn-core/tests/loop_rig/mod.rs"]
mod loop_rig;
mod rig_common;

use std::io::Write;
use std::net::TcpStream;
use std::time::{Duration, Instant};

use rig_common::*;
use tordyn_rig::frames::{
    decode_setpoint, decode_text, encode_measurement, Hello, MeasurementHead,
};
use tordyn_rig::io::{FrameReader, ReadOutcome};
use tordyn_rig::protocol::{frame_type, ErrorCode, FrameType, Role, Status, VERSION};
use tordyn_rig::server::{Server, ServerConfig, ServerHandle};
use tordyn_rig::session::{sensor_decls, Session};

const SAFE_A: f64 = 0.4;

/// A server of on-off with safe current 0.4 A, torque-meter-I limited to [-50, 50] N m.
fn server() -> ServerHandle {
    let model = rig_with_speeds();
    let settings = loop_settings();
    let mut serve = serve_section(&settings, SAFE_A);
    serve.ranges[0] = (-50.0, 50.0);
    serve.silent_periods = 5;
    let sess = Session::new(
        &model,
        &settings,
        strategy(&model, &settings, "on-off"),
        &serve,
        None,
    )
    .unwrap();
    let mut config = ServerConfig::new("127.0.0.1:0".parse().unwrap());
    config.silent_periods = 5;
    Server::bind(config, sess, None).unwrap().spawn()
}

struct Raw {
    s: TcpStream,
    r: FrameReader,
    buf: Vec<u8>,
}

impl Raw {
    fn connect(addr: &str, role: Role, version: u16) -> Raw {
        let model = rig_with_speeds();
        let s = TcpStream::connect(addr).unwrap();
        let mut raw = Raw {
            s,
            r: FrameReader::new(Duration::from_secs(2)),
            buf: vec![0; 9000],
        };
        let h = Hello {
            version,
            role,
            sampling_period_s: 1e-3,
            token: Vec::new(),
            sensors: sensor_decls(&model, &loop_settings()).unwrap(),
            dampers: model.dampers.iter().map(|d| d.name.clone()).collect(),
        };
        let n = h.encode(&mut raw.buf).unwrap();
        raw.s.write_all(&raw.buf[..n]).unwrap();
        raw
    }
    /// The next frame's type and a copy of it.
    fn next(&mut self) -> Option<(FrameType, Vec<u8>)> {
        match self.r.read(&mut self.s, Some(Duration::from_secs(2))) {
            Ok(ReadOutcome::Frame) => {
                Some((frame_type(self.r.frame()).unwrap(), self.r.frame().to_vec()))
            }
            _ => None,
        }
    }
    fn send(&mut self, seq: u64, t: f64, values: [f64; 4]) {
        let head = MeasurementHead { seq, time_s: t };
        let n = encode_measurement(&mut self.buf, head, &values, &[true; 4], &[0.0, 0.0]).unwrap();
        self.s.write_all(&self.buf[..n]).unwrap();
    }
    fn answer(&mut self) -> (u64, Status, [f64; 2]) {
        let (t, f) = self.next().expect("an answer");
        assert_eq!(t, FrameType::SetPoint);
        let mut sp = [0.0; 2];
        let mut diagnostics = vec![0.0; f[11] as usize];
        let (seq, st) = decode_setpoint(&f, &mut sp, &mut diagnostics).unwrap();
        (seq, st, sp)
    }
    fn error_code(&mut self) -> u16 {
        let (t, f) = self.next().expect("an error frame");
        assert_eq!(t, FrameType::Error);
        let code = decode_text(&f).unwrap().1;
        assert!(
            self.next().is_none(),
            "the connection is closed after an error"
        );
        code
    }
}

#[test]
fn silence_nan_and_out_of_range_give_the_safe_current() {
    let server = server();
    let addr = server.addr().to_string();
    let mut c = Raw::connect(&addr, Role::Control, VERSION);
    assert_eq!(c.next().unwrap().0, FrameType::Accept);
    // Speeds of opposite sign to the torque: on-off's high current, not the safe one.
    c.send(0, 0.0, [1.0, 1.0, 5.0, 5.0]);
    let (seq, st, sp) = c.answer();
    assert_eq!((seq, st), (0, Status::Ok));
    assert!(sp.iter().all(|i| *i != SAFE_A), "{sp:?}");
    // NaN, then out of its declared range: the safe current, status saying why.
    c.send(1, 1e-3, [f64::NAN, 1.0, 5.0, 5.0]);
    assert_eq!(c.answer(), (1, Status::SafeInvalidMeasurement, [SAFE_A; 2]));
    c.send(2, 2e-3, [50.5, 1.0, 5.0, 5.0]);
    assert_eq!(c.answer(), (2, Status::SafeInvalidMeasurement, [SAFE_A; 2]));
    c.send(3, 3e-3, [1.0, 1.0, 5.0, 5.0]);
    assert_eq!(c.answer().1, Status::Ok);
    // Silent for 5 periods (5 ms): the server commands the safe current on its own, echoing
    // the last sequence number.
    let t0 = Instant::now();
    let (seq, st, sp) = c.answer();
    let waited = t0.elapsed();
    assert_eq!((seq, st, sp), (3, Status::SafeSilent, [SAFE_A; 2]));
    assert!(waited >= Duration::from_millis(4), "{waited:?}");
    // Out of order: an error frame, closed.
    c.send(3, 4e-3, [1.0; 4]);
    loop {
        let (t, f) = c.next().expect("an error frame");
        if t == FrameType::Error {
            assert_eq!(decode_text(&f).unwrap().1, ErrorCode::OutOfOrder as u16);
            break;
        }
    }
    server.stop();
}

#[test]
fn protocol_violations_close_only_their_connection() {
    let server = server();
    let addr = server.addr().to_string();
    // Wrong version.
    let mut c = Raw::connect(&addr, Role::Control, VERSION + 1);
    assert_eq!(c.error_code(), ErrorCode::Version as u16);
    // A monitor watches while a controller runs; a second controller is refused.
    let mut m = Raw::connect(&addr, Role::Monitor, VERSION);
    assert_eq!(m.next().unwrap().0, FrameType::Accept);
    let mut c = Raw::connect(&addr, Role::Control, VERSION);
    assert_eq!(c.next().unwrap().0, FrameType::Accept);
    let mut c2 = Raw::connect(&addr, Role::Control, VERSION);
    let (t, f) = c2.next().unwrap();
    assert_eq!((t, decode_text(&f).unwrap().1), (FrameType::Refuse, 5));
    c.send(0, 0.0, [1.0; 4]);
    assert_eq!(c.answer().1, Status::Ok);
    assert_eq!(m.next().unwrap().0, FrameType::Monitor);
    // A set-point frame from the client is unexpected; a huge length prefix is oversized.
    c.s.write_all(&[1, 0, 0, 0, FrameType::SetPoint as u8])
        .unwrap();
    assert_eq!(c.error_code(), ErrorCode::Unexpected as u16);
    let mut c = Raw::connect(&addr, Role::Control, VERSION);
    assert_eq!(c.next().unwrap().0, FrameType::Accept);
    c.s.write_all(&u32::MAX.to_le_bytes()).unwrap();
    assert_eq!(c.error_code(), ErrorCode::Oversized as u16);
    // A truncated frame (half a measurement, then nothing): cut at the frame limit (1 s).
    let mut c = Raw::connect(&addr, Role::Control, VERSION);
    assert_eq!(c.next().unwrap().0, FrameType::Accept);
    c.s.write_all(&[60, 0, 0, 0, 4, 1, 2]).unwrap();
    assert_eq!(c.error_code(), ErrorCode::Truncated as u16);
    // After all that, a controller is served from sequence number 0 again.
    let mut c = Raw::connect(&addr, Role::Control, VERSION);
    let (t, f) = c.next().unwrap();
    assert_eq!(t, FrameType::Accept);
    let accept = tordyn_rig::frames::Accept::decode(&f).unwrap();
    assert_eq!(accept.version, VERSION);
    assert_eq!(
        accept.initial_setpoints_a.len(),
        2,
        "one initial set-point per damper"
    );
    c.send(0, 0.0, [1.0; 4]);
    assert_eq!(c.answer().0, 0);
    drop(c);
    // A version-1 rig is still served, with the version-1 accept it can read.
    // (Until the previous controller's linger has freed the controlling role.)
    let t0 = std::time::Instant::now();
    let (mut c, f) = loop {
        let mut c = Raw::connect(&addr, Role::Control, 1);
        let (t, f) = c.next().unwrap();
        if t == FrameType::Accept {
            break (c, f);
        }
        assert!(t0.elapsed().as_secs() < 3, "{t:?}");
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    let accept = tordyn_rig::frames::Accept::decode(&f).unwrap();
    assert_eq!((accept.version, accept.initial_setpoints_a.len()), (1, 0));
    c.send(0, 0.0, [1.0; 4]);
    assert_eq!(c.answer().1, Status::Ok);
    server.stop();
}

#[test]
fn json_lines_speak_the_same_protocol() {
    use std::io::{BufRead, BufReader};
    let model = rig_with_speeds();
    let settings = loop_settings();
    let sess = Session::new(
        &model,
        &settings,
        strategy(&model, &settings, "on-off"),
        &serve_section(&settings, SAFE_A),
        None,
    )
    .unwrap();
    let mut config = ServerConfig::new("127.0.0.1:0".parse().unwrap());
    config.json_lines = true;
    let server = Server::bind(config, sess, None).unwrap().spawn();
    let mut s = TcpStream::connect(server.addr()).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let mut lines = BufReader::new(s.try_clone().unwrap()).lines();
    let sensors: Vec<serde_json::Value> = sensor_decls(&model, &settings)
        .unwrap()
        .iter()
        .map(|d| serde_json::json!({"name": d.name, "unit": d.unit}))
        .collect();
    let dampers: Vec<&str> = model.dampers.iter().map(|d| d.name.as_str()).collect();
    let hello = serde_json::json!({"type": "hello", "version": VERSION, "role": "control", "sampling_period_s": 1e-3, "sensors": sensors, "dampers": dampers});
    writeln!(s, "{hello}").unwrap();
    let accept: serde_json::Value = serde_json::from_str(&lines.next().unwrap().unwrap()).unwrap();
    assert_eq!(
        (accept["type"].as_str(), accept["strategy"].as_str()),
        (Some("accept"), Some("on-off"))
    );
    // The same answers as the binary protocol's session for the same measurements.
    let mut reference = rig_common::session(&model, "on-off", SAFE_A);
    reference.begin(&Hello {
        version: VERSION,
        role: Role::Control,
        sampling_period_s: 1e-3,
        token: Vec::new(),
        sensors: sensor_decls(&model, &settings).unwrap(),
        dampers: dampers.iter().map(|d| d.to_string()).collect(),
    });
    let mut buf = vec![0u8; 2048];
    for (k, v) in [
        [1.0, 1.0, 5.0, 5.0],
        [-2.0, 1.0, 5.0, 4.0],
        [f64::NAN, 0.0, 0.0, 0.0],
    ]
    .iter()
    .enumerate()
    {
        let values: Vec<Option<f64>> = v
            .iter()
            .map(|x| Some(*x).filter(|x| x.is_finite()))
            .collect();
        let m = serde_json::json!({"type": "measurement", "seq": k, "time_s": k as f64 * 1e-3, "values": values, "coil_a": [0.0, 0.0]});
        writeln!(s, "{m}").unwrap();
        let a: serde_json::Value = serde_json::from_str(&lines.next().unwrap().unwrap()).unwrap();
        let n = encode_measurement(
            &mut buf,
            MeasurementHead {
                seq: k as u64,
                time_s: k as f64 * 1e-3,
            },
            v,
            &[true; 4],
            &[0.0, 0.0],
        )
        .unwrap();
        let (_, status) = reference.measurement(&buf[4..n]).unwrap();
        assert_eq!(a["seq"], k);
        assert_eq!(a["status"].as_str(), Some(status.name()));
        let sp: Vec<f64> = serde_json::from_value(a["setpoints_a"].clone()).unwrap();
        assert_eq!(sp, reference.setpoints_a(), "measurement {k}");
    }
    // A line that is not JSON: an error line, closed.
    writeln!(s, "not json").unwrap();
    let e: serde_json::Value = serde_json::from_str(&lines.next().unwrap().unwrap()).unwrap();
    assert_eq!(
        (e["type"].as_str(), e["code"].as_u64()),
        (Some("error"), Some(ErrorCode::Malformed as u64))
    );
    assert!(lines.next().is_none());
    server.stop();
}

#[test]
fn a_safe_current_per_damper_is_checked_commanded_and_reported_in_the_status() {
    // `[serve] safe_current_a = "open-loop-optimum"` hands the session one current per
    // damper: an inadmissible one is refused (and changes nothing), an admissible one is what
    // a NaN reading gets, and the monitoring status names it and its source.
    let model = rig_with_speeds();
    let mut session = session(&model, "on-off", SAFE_A);
    assert_eq!(session.safe_current_a(), &[SAFE_A, SAFE_A]);
    assert_eq!(session.safe_current_source(), "configured");
    let e = session
        .set_safe_current_a(&[0.3, 1e9], "open-loop-optimum")
        .unwrap_err();
    assert!(e.contains("admissible"), "{e}");
    assert!(session.set_safe_current_a(&[0.3], "x").is_err());
    assert_eq!(session.safe_current_a(), &[SAFE_A, SAFE_A]);
    session
        .set_safe_current_a(&[0.3, 0.5], "open-loop-optimum")
        .unwrap();
    let accept = session.accept().clone();
    session.begin(&Hello {
        version: VERSION,
        role: Role::Control,
        sampling_period_s: accept.sampling_period_s,
        token: Vec::new(),
        sensors: accept.sensors.clone(),
        dampers: accept.dampers.clone(),
    });
    let mut buf = [0u8; 512];
    let n = encode_measurement(
        &mut buf,
        MeasurementHead {
            seq: 0,
            time_s: 0.0,
        },
        &[f64::NAN, 1.0, 150.0, 150.0],
        &[true; 4],
        &[0.0, 0.0],
    )
    .unwrap();
    let (_, status) = session.measurement(&buf[4..n]).unwrap();
    assert_eq!(status, Status::SafeInvalidMeasurement);
    assert_eq!(session.setpoints_a(), &[0.3, 0.5]);
    let server = Server::bind(
        ServerConfig::new("127.0.0.1:0".parse().unwrap()),
        session,
        None,
    )
    .unwrap();
    let state: serde_json::Value = serde_json::from_str(&server.live().json()).unwrap();
    assert_eq!(state["safe_current_a"], serde_json::json!([0.3, 0.5]));
    assert_eq!(state["safe_current_source"], "open-loop-optimum");
}
