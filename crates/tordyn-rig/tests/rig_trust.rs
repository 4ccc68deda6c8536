//! A controller a rig can trust (issue 28 items 1-3), over the real TCP server on loopback:
//! +inf and 1e20 readings get the safe current and never reach any strategy of the shipped
//! example file (whose `[serve]` has no `[[serve.range]]`: the model's physically possible
//! ranges apply); a strategy whose state goes non-finite is reset and says so; eight
//! connections that never send a hello and eight monitors cannot keep the controller out; a
//! controller that stops reading is dropped within the send limit and the next one is served.

use std::io::Write;
use std::net::TcpStream;
use std::time::{Duration, Instant};

use tordyn_core::control::file::{parse_control, ControlFile};
use tordyn_core::control::registry;
use tordyn_core::control::strategy::{Sample, Strategy};
use tordyn_core::Model;
use tordyn_rig::frames::{decode_setpoint, encode_measurement, Hello, MeasurementHead};
use tordyn_rig::io::{FrameReader, ReadOutcome};
use tordyn_rig::protocol::{frame_type, FrameType, Role, Status, VERSION};
use tordyn_rig::server::{Server, ServerConfig, ServerHandle};
use tordyn_rig::session::{sensor_decls, Session};

fn example(name: &str) -> String {
    std::fs::read_to_string(format!(
        "{}/../../examples/{name}",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
}

/// The shipped lab rig and its control file, the model with the loop's sensors.
fn shipped() -> (Model, ControlFile) {
    let model = tordyn_core::model::parse_model(&example("lab-rig.toml"), "lab-rig.toml").unwrap();
    let control = parse_control(&example("lab-rig.control.toml"), "lab-rig.control.toml").unwrap();
    let model = control.model_with_sensors(&model).unwrap();
    (model, control)
}

fn server_for(model: &Model, control: &ControlFile, strategy: usize) -> (ServerHandle, Hello) {
    let settings = control.loop_for(model);
    let built = registry::build(&control.strategies[strategy], model, &settings).unwrap();
    let session = Session::new(model, &settings, built, &control.serve, None).unwrap();
    let config = ServerConfig::new("127.0.0.1:0".parse().unwrap());
    let hello = Hello {
        version: VERSION,
        role: Role::Control,
        sampling_period_s: 1.0 / settings.sampling_hz,
        token: Vec::new(),
        sensors: sensor_decls(model, &settings).unwrap(),
        dampers: model.dampers.iter().map(|d| d.name.clone()).collect(),
    };
    (Server::bind(config, session, None).unwrap().spawn(), hello)
}

struct Client {
    s: TcpStream,
    r: FrameReader,
    buf: Vec<u8>,
    sensors: usize,
    dampers: usize,
}

impl Client {
    fn connect(addr: &str, hello: &Hello, role: Role) -> Client {
        let mut c = Client {
            s: TcpStream::connect(addr).unwrap(),
            r: FrameReader::new(Duration::from_secs(2)),
            buf: vec![0; 9000],
            sensors: hello.sensors.len(),
            dampers: hello.dampers.len(),
        };
        let h = Hello {
            role,
            ..hello.clone()
        };
        let n = h.encode(&mut c.buf).unwrap();
        c.s.write_all(&c.buf[..n]).unwrap();
        c
    }
    fn next(&mut self) -> Option<(FrameType, Vec<u8>)> {
        match self.r.read(&mut self.s, Some(Duration::from_secs(3))) {
            Ok(ReadOutcome::Frame) => {
                Some((frame_type(self.r.frame()).unwrap(), self.r.frame().to_vec()))
            }
            _ => None,
        }
    }
    fn send(&mut self, seq: u64, t: f64, value: f64) -> std::io::Result<()> {
        let values = vec![value; self.sensors];
        let valid = vec![true; self.sensors];
        let coil = vec![0.0; self.dampers];
        let head = MeasurementHead { seq, time_s: t };
        let n = encode_measurement(&mut self.buf, head, &values, &valid, &coil).unwrap();
        self.s.write_all(&self.buf[..n])
    }
    fn answer(&mut self) -> (Status, Vec<f64>) {
        let (t, f) = self.next().expect("an answer");
        assert_eq!(t, FrameType::SetPoint, "{f:?}");
        let mut sp = vec![0.0; self.dampers];
        let mut diagnostics = vec![0.0; f[11] as usize];
        let (_, st) = decode_setpoint(&f, &mut sp, &mut diagnostics).unwrap();
        (st, sp)
    }
}

/// A vibration of the size the rig sees (a few N m at 54 Hz) for sample `k`.
fn reading(k: u64, period_s: f64) -> f64 {
    3.0 * (2.0 * std::f64::consts::PI * 54.4 * k as f64 * period_s).sin()
}

#[test]
fn absurd_readings_get_the_safe_current_on_every_shipped_strategy() {
    let (model, control) = shipped();
    assert!(
        control.serve.ranges.iter().all(|r| r.0.is_infinite()),
        "the shipped file sets no [[serve.range]]"
    );
    let safe = control.serve.safe_current_a;
    for (k, entry) in control.strategies.iter().enumerate() {
        let (server, hello) = server_for(&model, &control, k);
        let addr = server.addr().to_string();
        let mut c = Client::connect(&addr, &hello, Role::Control);
        assert_eq!(c.next().unwrap().0, FrameType::Accept);
        let h = hello.sampling_period_s;
        let mut seq = 0;
        let mut step = |c: &mut Client, value: Option<f64>| {
            let v = value.unwrap_or_else(|| reading(seq, h));
            c.send(seq, seq as f64 * h, v).unwrap();
            seq += 1;
            c.answer()
        };
        for _ in 0..50 {
            assert_eq!(step(&mut c, None).0, Status::Ok, "{}", entry.name);
        }
        for absurd in [f64::INFINITY, 1e20, f64::NEG_INFINITY] {
            let (st, sp) = step(&mut c, Some(absurd));
            assert_eq!(
                st,
                Status::SafeInvalidMeasurement,
                "{} {absurd}",
                entry.name
            );
            assert!(
                sp.iter().all(|i| *i == safe),
                "{} {absurd}: {sp:?}",
                entry.name
            );
        }
        // The strategy never saw them: its answers go on, finite and not frozen.
        for _ in 0..200 {
            let (st, sp) = step(&mut c, None);
            assert_eq!(st, Status::Ok, "{}", entry.name);
            assert!(sp.iter().all(|i| i.is_finite()), "{}: {sp:?}", entry.name);
        }
        drop(c);
        server.stop();
    }
}

/// A strategy whose observer overflows on a large reading (as a Kalman filter fed a wild
/// value does) and then would answer NaN for ever.
struct Overflowing {
    state: f64,
    resets: std::sync::Arc<std::sync::atomic::AtomicUsize>,
}

impl Strategy for Overflowing {
    fn name(&self) -> &'static str {
        "overflowing"
    }
    fn reset(&mut self) {
        self.state = 0.0;
        self.resets
            .fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    }
    fn update(&mut self, sample: &Sample<'_>, setpoints_a: &mut [f64]) {
        self.state = self.state * 0.5 + sample.measured[0] * 1e300 * 1e300;
        // Clipped to a current as the clipped strategies do: finite set-points from a NaN
        // state (a comparison with NaN is false), so only the state shows the failure.
        let command = if self.state > 0.0 { 1.0 } else { 0.0 };
        setpoints_a.fill(command);
    }
    fn healthy(&self) -> bool {
        self.state.is_finite()
    }
}

/// A strategy whose state goes non-finite while its set-points stay finite: reset, the safe
/// current with status 3 (safe-strategy), and its answers again after it.
#[test]
fn a_strategy_whose_state_goes_non_finite_is_reset() {
    let (model, control) = shipped();
    let settings = control.loop_for(&model);
    let resets = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let strategy = Box::new(Overflowing {
        state: 0.0,
        resets: resets.clone(),
    });
    let session = Session::new(&model, &settings, strategy, &control.serve, None).unwrap();
    let server = Server::bind(
        ServerConfig::new("127.0.0.1:0".parse().unwrap()),
        session,
        None,
    )
    .unwrap()
    .spawn();
    let (_, hello) = server_for(&model, &control, 0);
    let addr = server.addr().to_string();
    let mut c = Client::connect(&addr, &hello, Role::Control);
    assert_eq!(c.next().unwrap().0, FrameType::Accept);
    let h = hello.sampling_period_s;
    c.send(0, 0.0, 0.0).unwrap();
    assert_eq!(c.answer().0, Status::Ok);
    // (After the first answer: the run's own reset at its start is done.)
    let after_begin = resets.load(std::sync::atomic::Ordering::SeqCst);
    // 10 N m is a possible reading; the strategy overflows on it (1e601 N m inside).
    c.send(1, h, 10.0).unwrap();
    let (st, sp) = c.answer();
    assert_eq!(st, Status::SafeStrategy);
    assert!(
        sp.iter().all(|i| *i == control.serve.safe_current_a),
        "{sp:?}"
    );
    assert_eq!(
        resets.load(std::sync::atomic::Ordering::SeqCst),
        after_begin + 1
    );
    c.send(2, 2.0 * h, 0.0).unwrap();
    assert_eq!(c.answer().0, Status::Ok, "the reset strategy answers again");
    drop(c);
    server.stop();
}

#[test]
fn idle_connections_and_monitors_cannot_keep_the_controller_out() {
    let (model, control) = shipped();
    let (server, hello) = server_for(&model, &control, 0);
    let addr = server.addr().to_string();
    // Eight connections that never send anything (the default --max-connections 8).
    let idle: Vec<TcpStream> = (0..8).map(|_| TcpStream::connect(&addr).unwrap()).collect();
    std::thread::sleep(Duration::from_millis(50));
    // Eight monitors from one address: five get a slot (two of the eight stay for the
    // controller and a newcomer, one of the six monitor slots for another host).
    let mut accepted = Vec::new();
    let mut refused = 0;
    for _ in 0..8 {
        let mut m = Client::connect(&addr, &hello, Role::Monitor);
        match m.next().map(|f| f.0) {
            Some(FrameType::Accept) => accepted.push(m),
            Some(FrameType::Refuse) => refused += 1,
            other => panic!("a monitor got {other:?}"),
        }
    }
    assert_eq!((accepted.len(), refused), (5, 3));
    let t0 = Instant::now();
    let mut c = Client::connect(&addr, &hello, Role::Control);
    assert_eq!(c.next().unwrap().0, FrameType::Accept);
    c.send(0, 0.0, 1.0).unwrap();
    assert_eq!(c.answer().0, Status::Ok);
    eprintln!("controller served after {:?}", t0.elapsed());
    drop(idle);
    drop(c);
    drop(accepted);
    server.stop();
}

/// A TCP connection to `to` from the loopback address `from` (127.0.0.0/8 is all loopback
/// on Linux: distinct peers on one machine). std cannot bind before connecting, hence libc.
#[cfg(target_os = "linux")]
fn connect_from(from: std::net::Ipv4Addr, to: std::net::SocketAddr) -> TcpStream {
    use std::os::fd::FromRawFd;
    let std::net::SocketAddr::V4(to) = to else {
        panic!("IPv4 only")
    };
    let addr = |ip: std::net::Ipv4Addr, port: u16| libc::sockaddr_in {
        sin_family: libc::AF_INET as libc::sa_family_t,
        sin_port: port.to_be(),
        sin_addr: libc::in_addr {
            s_addr: u32::from(ip).to_be(),
        },
        sin_zero: [0; 8],
    };
    let len = std::mem::size_of::<libc::sockaddr_in>() as libc::socklen_t;
    // SAFETY: a fresh socket, sockaddr_in values of the stated length; the fd is owned by
    // the returned stream.
    unsafe {
        let fd = libc::socket(libc::AF_INET, libc::SOCK_STREAM, 0);
        assert!(fd >= 0);
        let local = addr(from, 0);
        let remote = addr(*to.ip(), to.port());
        assert_eq!(
            libc::bind(fd, (&local as *const libc::sockaddr_in).cast(), len),
            0
        );
        assert_eq!(
            libc::connect(fd, (&remote as *const libc::sockaddr_in).cast(), len),
            0
        );
        TcpStream::from_raw_fd(fd)
    }
}

/// Per-peer caps (issue 28): one address cannot take every monitor slot, and a host that
/// floods the server with silent connections closes its own, not another host's connection
/// that is about to send its hello.
#[cfg(target_os = "linux")]
#[test]
fn one_address_cannot_crowd_out_another() {
    let (model, control) = shipped();
    let (server, hello) = server_for(&model, &control, 0);
    let addr = server.addr();
    let (flood, other) = ("127.0.0.2".parse().unwrap(), "127.0.0.3".parse().unwrap());
    // The other host connects first (its hello comes later), then the flood fills every slot
    // and keeps connecting: each newcomer takes the slot of the flood's own oldest.
    let mut waiting = connect_from(other, addr);
    let silent: Vec<TcpStream> = (0..12).map(|_| connect_from(flood, addr)).collect();
    std::thread::sleep(Duration::from_millis(50));
    let mut c = Client {
        s: waiting.try_clone().unwrap(),
        r: FrameReader::new(Duration::from_secs(2)),
        buf: vec![0; 9000],
        sensors: hello.sensors.len(),
        dampers: hello.dampers.len(),
    };
    let n = hello.encode(&mut c.buf).unwrap();
    waiting.write_all(&c.buf[..n]).unwrap();
    assert_eq!(
        c.next().map(|f| f.0),
        Some(FrameType::Accept),
        "the first-come host was closed for the flood"
    );
    c.send(0, 0.0, 1.0).unwrap();
    assert_eq!(c.answer().0, Status::Ok);
    drop(silent);
    // Monitors: the flood gets five of the six monitor slots, the other host the sixth.
    let monitor_from = |ip| {
        let mut m = Client {
            s: connect_from(ip, addr),
            r: FrameReader::new(Duration::from_secs(2)),
            buf: vec![0; 9000],
            sensors: hello.sensors.len(),
            dampers: hello.dampers.len(),
        };
        let h = Hello {
            role: Role::Monitor,
            ..hello.clone()
        };
        let n = h.encode(&mut m.buf).unwrap();
        m.s.write_all(&m.buf[..n]).unwrap();
        let kind = m.next().map(|f| f.0);
        (m, kind)
    };
    let mut flooded = Vec::new();
    for _ in 0..6 {
        let (m, kind) = monitor_from(flood);
        if kind == Some(FrameType::Accept) {
            flooded.push(m);
        }
    }
    assert_eq!(flooded.len(), 5, "monitors from one address");
    let (_watching, kind) = monitor_from(other);
    assert_eq!(kind, Some(FrameType::Accept), "the other host's monitor");
    drop(c);
    server.stop();
}

#[test]
fn a_controller_that_stops_reading_is_dropped_and_the_next_is_served() {
    let (model, control) = shipped();
    let (server, hello) = server_for(&model, &control, 0);
    let addr = server.addr().to_string();
    let mut stuck = Client::connect(&addr, &hello, Role::Control);
    assert_eq!(stuck.next().unwrap().0, FrameType::Accept);
    // Send and never read: the answers fill the socket buffers, then the server's send waits
    // at most its send limit (1 s) and drops the client.
    let t0 = Instant::now();
    let h = hello.sampling_period_s;
    let mut seq = 0u64;
    stuck
        .s
        .set_write_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    while stuck.send(seq, seq as f64 * h, 1.0).is_ok() && t0.elapsed() < Duration::from_secs(30) {
        seq += 1;
    }
    let dropped_after = t0.elapsed();
    // The next controller is served (within the send limit and the linger of the dropped one).
    let t1 = Instant::now();
    let served = loop {
        let mut c = Client::connect(&addr, &hello, Role::Control);
        match c.next().map(|f| f.0) {
            Some(FrameType::Accept) => break c,
            Some(FrameType::Refuse) if t1.elapsed() < Duration::from_secs(3) => {
                std::thread::sleep(Duration::from_millis(20))
            }
            other => panic!("after {:?}: {other:?}", t1.elapsed()),
        }
    };
    let waited = t1.elapsed();
    eprintln!(
        "{seq} frames sent unread; the stuck client's writes failed after {dropped_after:?}; \
         the next controller served after {waited:?}"
    );
    assert!(waited < Duration::from_millis(1500), "{waited:?}");
    let mut c = served;
    c.send(0, 0.0, 1.0).unwrap();
    assert_eq!(c.answer().0, Status::Ok);
    drop(stuck);
    server.stop();
}

/// Monitors that leave an idle server give back their slot and their channel (each held a
/// 256-frame queue, 262 KB, until an exchange found it closed; 400 monitors: +105 MB).
#[test]
fn monitors_that_leave_free_their_slot_and_channel() {
    let (model, control) = shipped();
    let (server, hello) = server_for(&model, &control, 0);
    let addr = server.addr().to_string();
    for round in 0..3 {
        let monitors: Vec<Client> = (0..5)
            .map(|_| {
                let mut m = Client::connect(&addr, &hello, Role::Monitor);
                assert_eq!(m.next().unwrap().0, FrameType::Accept, "round {round}");
                m
            })
            .collect();
        // (Each registers its channel right after its accept frame.)
        let t0 = Instant::now();
        while server.monitor_channels() < 5 && t0.elapsed() < Duration::from_secs(2) {
            std::thread::sleep(Duration::from_millis(1));
        }
        assert_eq!(server.monitor_channels(), 5);
        drop(monitors);
        let t0 = Instant::now();
        while server.monitor_channels() > 0 && t0.elapsed() < Duration::from_secs(2) {
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(server.monitor_channels(), 0, "round {round}");
        eprintln!("round {round}: channels freed after {:?}", t0.elapsed());
    }
    server.stop();
}

/// The silent watchdog keeps its stated precision (docs/protocol.md: within a millisecond of
/// `silent_periods` periods): measured over 30 silences of 2 ms at 1 kHz. A socket receive
/// timeout counted in kernel ticks made 1 ms into 8-12 ms.
#[test]
fn the_silent_watchdog_is_on_time() {
    let (model, control) = shipped();
    let settings = control.loop_for(&model);
    let built = registry::build(&control.strategies[0], &model, &settings).unwrap();
    let session = Session::new(&model, &settings, built, &control.serve, None).unwrap();
    let mut config = ServerConfig::new("127.0.0.1:0".parse().unwrap());
    config.silent_periods = 2;
    let server = Server::bind(config, session, None).unwrap().spawn();
    let (_, hello) = server_for(&model, &control, 0);
    let silence = 2.0 * hello.sampling_period_s;
    let addr = server.addr().to_string();
    let mut c = Client::connect(&addr, &hello, Role::Control);
    assert_eq!(c.next().unwrap().0, FrameType::Accept);
    let mut late_ms = Vec::new();
    for seq in 0..30u64 {
        c.send(seq, seq as f64, 1.0).unwrap();
        let sent = Instant::now();
        // Silences of the last round may still be queued before the answer.
        while c.answer().0 == Status::SafeSilent {}
        assert_eq!(c.answer().0, Status::SafeSilent);
        late_ms.push((sent.elapsed().as_secs_f64() - silence) * 1e3);
    }
    late_ms.sort_by(f64::total_cmp);
    let median = late_ms[late_ms.len() / 2];
    eprintln!(
        "watchdog lateness after {} ms of silence: median {median:.3} ms, max {:.3} ms",
        silence * 1e3,
        late_ms[late_ms.len() - 1]
    );
    assert!(late_ms[0] >= -0.05, "early: {late_ms:?}");
    // Reason: the stated bound, a millisecond; the median, so that one descheduling of this
    // 2-core machine's busy test run does not decide it.
    assert!(median < 1.0, "{late_ms:?}");
    drop(c);
    server.stop();
}

/// JSON lines are strict: an unknown role, numeric `valid` flags, a `valid` array shorter than
/// the values, a hello without `version` are malformed (error code 1), not defaults (an
/// unknown role became control, `valid: [1, 1]` meant "all invalid", a short array was padded).
#[test]
fn json_lines_refuse_what_they_used_to_guess() {
    use std::io::{BufRead, BufReader};
    let (model, control) = shipped();
    let settings = control.loop_for(&model);
    let built = registry::build(&control.strategies[0], &model, &settings).unwrap();
    let session = Session::new(&model, &settings, built, &control.serve, None).unwrap();
    let mut config = ServerConfig::new("127.0.0.1:0".parse().unwrap());
    config.json_lines = true;
    let server = Server::bind(config, session, None).unwrap().spawn();
    let sensors: Vec<serde_json::Value> = sensor_decls(&model, &settings)
        .unwrap()
        .iter()
        .map(|d| serde_json::json!({"name": d.name, "unit": d.unit}))
        .collect();
    let dampers: Vec<&str> = model.dampers.iter().map(|d| d.name.as_str()).collect();
    let period = 1.0 / settings.sampling_hz;
    let hello = |role: &str| {
        serde_json::json!({"type": "hello", "version": VERSION, "role": role,
            "sampling_period_s": period, "sensors": sensors, "dampers": dampers})
    };
    let n = sensors.len();
    let exchange = |first: serde_json::Value, second: Option<serde_json::Value>| loop {
        let mut s = TcpStream::connect(server.addr()).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        let mut lines = BufReader::new(s.try_clone().unwrap()).lines();
        writeln!(s, "{first}").unwrap();
        let mut last: serde_json::Value =
            serde_json::from_str(&lines.next().unwrap().unwrap()).unwrap();
        // The last connection may still hold the controller for a moment: ask again.
        if last["type"] == "refuse" && last["code"] == 5 {
            std::thread::sleep(Duration::from_millis(20));
            continue;
        }
        if let Some(m) = &second {
            writeln!(s, "{m}").unwrap();
            last = serde_json::from_str(&lines.next().unwrap().unwrap()).unwrap();
        }
        break last;
    };
    let malformed = |v: &serde_json::Value| v["type"] == "error" && v["code"] == 1;
    assert!(malformed(&exchange(hello("spectator"), None)));
    let mut no_version = hello("control");
    no_version.as_object_mut().unwrap().remove("version");
    assert!(malformed(&exchange(no_version, None)));
    let measurement = |valid: serde_json::Value| {
        serde_json::json!({"type": "measurement", "seq": 0, "time_s": 0.0,
            "values": vec![1.0; n], "valid": valid, "coil_a": vec![0.0; dampers.len()]})
    };
    for bad in [serde_json::json!(vec![1; n]), serde_json::json!([true])] {
        let answer = exchange(hello("control"), Some(measurement(bad.clone())));
        assert!(malformed(&answer), "valid = {bad}: {answer}");
    }
    let answer = exchange(
        hello("control"),
        Some(measurement(serde_json::json!(vec![true; n]))),
    );
    assert_eq!(answer["type"], "setpoint", "{answer}");
    server.stop();
}

/// A connection that sends no hello gets error 8 (timeout) after the hello limit (1 s), as
/// documented; it used to get 2 (truncated).
#[test]
fn no_hello_in_time_is_error_8() {
    let (model, control) = shipped();
    let (server, _) = server_for(&model, &control, 0);
    let mut s = TcpStream::connect(server.addr()).unwrap();
    let mut r = FrameReader::new(Duration::from_secs(5));
    let t0 = Instant::now();
    match r.read(&mut s, Some(Duration::from_secs(5))) {
        Ok(ReadOutcome::Frame) => {}
        other => panic!("{other:?}"),
    }
    assert_eq!(frame_type(r.frame()).unwrap(), FrameType::Error);
    let (_, code, text) = tordyn_rig::frames::decode_text(r.frame()).unwrap();
    assert_eq!(
        code,
        tordyn_rig::protocol::ErrorCode::Timeout as u16,
        "{text}"
    );
    eprintln!("error 8 after {:?}: {text}", t0.elapsed());
    server.stop();
}
