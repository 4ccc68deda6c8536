//! `tordyn serve`, `tordyn log` and `--controller` end to end (issue 14 item 6): `tordyn
//! control --controller` equals the in-process run byte for byte; a server killed with
//! SIGKILL mid-run leaves a log that reads back whole up to its last exchange, and the
//! simulator finishes on the safe current from the sample the link was lost at (exit 3), one period
//! after the last answer; a non-loopback bind without a token is refused; a torn last row is
//! left out and reported.

mod common;

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{scratch, stderr, stdout, tordyn};

const CONTROL: &str = r#"
[loop]
sampling_hz = 1000.0
sensors = ["torque-meter-I", "torque-meter-II"]
seed = 3

[[loop.measurement]]
sensor = "torque-meter-II"
noise_std = 0.01
anti_alias_corner_hz = 400.0

[[strategy]]
name = "clipped-optimal"
kind = "clipped-optimal"

[[scenario]]
name = "resonant"
kind = "resonant"
duration_s = 0.2
drive = "ideal"

[serve]
safe_current_a = 0.0
silent_periods = 20
"#;

fn model() -> String {
    format!("{}/../../examples/lab-rig.toml", env!("CARGO_MANIFEST_DIR"))
}

/// `tordyn serve` on a free loopback port; the child and its address (from its first line).
fn serve(control: &Path, log: Option<&Path>) -> (Child, String) {
    let (child, addr, _) = serve_with(control, log, &[]);
    (child, addr)
}

/// [`serve`] with `extra` arguments; also its first line.
fn serve_with(control: &Path, log: Option<&Path>, extra: &[&str]) -> (Child, String, String) {
    let m = model();
    let c = control.to_str().unwrap();
    let mut args = vec!["--control", c, "--model", &m, "--listen", "127.0.0.1:0"];
    args.extend(extra);
    if let Some(l) = log {
        args.extend(["--log", l.to_str().unwrap()]);
    }
    common::spawn_serve(&args)
}

/// `tordyn control` of the control file `text` (in a fresh `name` directory) in process and
/// through a `tordyn serve` of it: the two output directories.
fn in_process_and_over_tcp(name: &str, text: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let dir = scratch(name);
    let control = dir.join("one.control.toml");
    std::fs::write(&control, text).unwrap();
    let (mut server, addr) = serve(&control, None);
    let c = control.to_str().unwrap();
    let (a, b) = (dir.join("a"), dir.join("b"));
    let url = format!("tcp://{addr}");
    for (out, remote) in [(&a, None), (&b, Some(url.as_str()))] {
        let mut args = vec!["control", "--control", c, "--out", out.to_str().unwrap()];
        let m = model();
        args.insert(1, &m);
        if let Some(u) = remote {
            args.extend(["--controller", u]);
        }
        let o = tordyn(&args);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    server.kill().unwrap();
    let _ = server.wait();
    (a, b)
}

#[test]
fn control_over_tcp_writes_the_in_process_history_byte_for_byte() {
    let (a, b) = in_process_and_over_tcp("serve-control", CONTROL);
    let x = std::fs::read(a.join("run--resonant--clipped-optimal.csv")).unwrap();
    let y = std::fs::read(b.join("run--resonant--remote.csv")).unwrap();
    // Every recorded signal in shortest round-trip form: equal text is equal bits.
    assert!(x.len() > 10_000);
    assert!(x == y, "the histories differ");
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(b.join("controller.json")).unwrap()).unwrap();
    assert_eq!(report["runs"][0]["link"]["on_time"], 201);
    assert_eq!(report["runs"][0]["link"]["safe_samples"], 0);
}

/// Issue 28 item 8: a `constant` strategy at a non-zero current holds it from before t = 0 in
/// process; over TCP the accept (protocol version 2) carries that initial current, so the
/// lock-step run is the in-process one bit for bit, the first samples included.
#[test]
fn a_constant_strategy_over_tcp_starts_at_its_own_current_bit_for_bit() {
    let text = CONTROL.replace(
        "name = \"clipped-optimal\"\nkind = \"clipped-optimal\"",
        "name = \"held\"\nkind = \"constant\"\ncurrent_a = 0.7",
    );
    assert!(text.contains("current_a = 0.7"));
    let (a, b) = in_process_and_over_tcp("serve-constant", &text);
    let x = std::fs::read_to_string(a.join("run--resonant--held.csv")).unwrap();
    let y = std::fs::read_to_string(b.join("run--resonant--remote.csv")).unwrap();
    // The coil current is 0.7 A from the first row on (not a rise from 0 A).
    let header: Vec<&str> = x.lines().next().unwrap().split(',').collect();
    let coil = header
        .iter()
        .position(|h| h.starts_with("coil") || h.contains("current"))
        .unwrap_or_else(|| panic!("no coil current column in {header:?}"));
    let first: Vec<&str> = x.lines().nth(1).unwrap().split(',').collect();
    assert_eq!(first[coil].parse::<f64>().unwrap(), 0.7, "{}", header[coil]);
    assert!(x.len() > 10_000);
    assert!(x == y, "the histories differ");
}

#[test]
fn sigterm_stops_the_server_with_a_stop_event_in_its_log() {
    let dir = scratch("serve-sigterm");
    let control = dir.join("one.control.toml");
    std::fs::write(&control, CONTROL).unwrap();
    let log = dir.join("rig.log.csv");
    let (mut server, _addr) = serve(&control, Some(&log));
    let pid = server.id().to_string();
    let killed = Command::new("kill").args(["-TERM", &pid]).status().unwrap();
    assert!(killed.success());
    let status = server.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(&mut server.stderr.take().unwrap(), &mut err).unwrap();
    assert_eq!(status.code(), Some(128 + 15), "{err}");
    assert!(err.contains("stopped by SIGTERM"), "{err}");
    assert!(!err.contains("temporary files"), "{err}");
    let text = std::fs::read_to_string(&log).unwrap();
    let last = text.lines().last().unwrap();
    assert!(
        last.contains(",stop,") && last.contains("stopped by SIGTERM"),
        "{last}"
    );
}

#[test]
fn non_loopback_bind_without_token_is_refused() {
    let dir = scratch("serve-bind");
    let control = dir.join("one.control.toml");
    std::fs::write(&control, CONTROL).unwrap();
    let o = tordyn(&[
        "serve",
        "--control",
        control.to_str().unwrap(),
        "--model",
        &model(),
        "--listen",
        "0.0.0.0:0",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stdout(&o));
    assert!(stderr(&o).contains("--token"), "{}", stderr(&o));
    let o = tordyn(&[
        "serve",
        "--control",
        control.to_str().unwrap(),
        "--model",
        &model(),
        "--http",
        "0.0.0.0:0",
    ]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn sigkill_mid_run_leaves_a_whole_log_and_the_run_finishes_on_the_safe_current() {
    let dir = scratch("serve-kill");
    let control = dir.join("one.control.toml");
    std::fs::write(&control, CONTROL).unwrap();
    let log = dir.join("frames.csv");
    let (mut server, addr) = serve(&control, Some(&log));
    let out = dir.join("sim");
    let url = format!("tcp://{addr}");
    let sim = Command::new(env!("CARGO_BIN_EXE_tordyn"))
        .args([
            "simulate",
            &model(),
            "--duration",
            "6",
            "--control",
            control.to_str().unwrap(),
        ])
        .args([
            "--controller",
            &url,
            "--safe-current",
            "0.25",
            "--out",
            out.to_str().unwrap(),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Kill the server once a few hundred exchanges are in the log.
    let t0 = Instant::now();
    while std::fs::read(&log).map_or(0, |b| b.iter().filter(|c| **c == b'\n').count()) < 300 {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "the run did not start"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    server.kill().unwrap(); // SIGKILL
    let _ = server.wait();
    let o = sim.wait_with_output().unwrap();
    // Exit 3: the link was lost (the files are written all the same).
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(err.contains("was lost at t ="), "{err}");
    // The run: lost one period after its last answer, finished on the safe current.
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("simulate.json")).unwrap()).unwrap();
    let link = &s["link"];
    let lost = link["disconnected_at_s"]
        .as_f64()
        .expect("the loss is reported");
    let last = link["last_answer_s"].as_f64().unwrap();
    assert!(
        (lost - last - 1e-3).abs() < 1e-9,
        "last answer {last} s, lost {lost} s"
    );
    let csv = std::fs::read_to_string(out.join("simulate.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    let final_time: f64 = rows
        .last()
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!((final_time - 6.0).abs() < 1e-9);
    let header: Vec<&str> = rows[0].split(',').collect();
    let cmd = header.iter().position(|h| *h == "command_0_a").unwrap();
    for r in &rows[1..] {
        let f: Vec<&str> = r.split(',').collect();
        if f[0].parse::<f64>().unwrap() >= lost + 1e-9 {
            assert_eq!(f[cmd], "0.25", "at {}", f[0]);
        }
    }
    // The log: whole rows only, every exchange from 0 without a gap, up to the answers the
    // run got (the last may be lost with the kill, either before it was logged or on its way).
    let o = tordyn(&[
        "log",
        log.to_str().unwrap(),
        "--out",
        dir.join("log").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let sum: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("log/log_summary.json")).unwrap()).unwrap();
    assert_eq!(sum["sequence_gaps"], 0);
    assert_eq!(sum["first_seq"], 0);
    let logged = sum["exchanges"].as_i64().unwrap();
    let answered = link["on_time"].as_i64().unwrap();
    assert!(
        (logged - answered).abs() <= 1,
        "logged {logged}, answered {answered}"
    );
    assert!(std::fs::metadata(dir.join("log/log.svg")).unwrap().len() > 1000);
    // A glued row (an old server on a full disk) is skipped and reported, the rest read; a
    // second connection is drawn as a series of its own (no retrace to t = 0).
    let text = std::str::from_utf8(&std::fs::read(&log).unwrap())
        .unwrap()
        .to_string();
    let rows: Vec<&str> = text.lines().collect();
    let exchanges: Vec<&str> = rows
        .iter()
        .copied()
        .filter(|l| l.contains(",exchange,"))
        .collect();
    let mut edited: Vec<String> = rows.iter().map(|l| l.to_string()).collect();
    let second: Vec<String> = exchanges
        .iter()
        .map(|l| {
            let mut f: Vec<&str> = l.splitn(3, ',').collect();
            f[1] = "99";
            f.join(",")
        })
        .collect();
    edited.insert(
        edited.len() / 2,
        format!("{}{}", &exchanges[3][..20], exchanges[4]),
    );
    edited.extend(second);
    let glued = dir.join("glued.csv");
    std::fs::write(&glued, edited.join("\n") + "\n").unwrap();
    let o = tordyn(&[
        "log",
        glued.to_str().unwrap(),
        "--out",
        dir.join("glued").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("1 malformed row"), "{}", stderr(&o));
    let g: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("glued/log_summary.json")).unwrap())
            .unwrap();
    assert_eq!(
        (g["skipped_rows"].as_i64(), g["connections"].as_i64()),
        (Some(1), Some(2))
    );
    let svg = std::fs::read_to_string(dir.join("glued/log.svg")).unwrap();
    assert!(svg.contains("(connection 99)"), "one series per connection");
    // A torn last row (the file cut inside it) is left out and reported.
    let bytes = std::fs::read(&log).unwrap();
    let cut = bytes.len() - 7;
    let torn = dir.join("torn.csv");
    std::fs::write(&torn, &bytes[..cut]).unwrap();
    let o = tordyn(&[
        "log",
        torn.to_str().unwrap(),
        "--out",
        dir.join("torn").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("torn row"), "{}", stderr(&o));
    let t: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("torn/log_summary.json")).unwrap()).unwrap();
    let last_is_exchange = std::str::from_utf8(&bytes)
        .unwrap()
        .lines()
        .last()
        .unwrap()
        .contains(",exchange,");
    assert_eq!(
        t["exchanges"].as_i64().unwrap(),
        logged - last_is_exchange as i64
    );
    assert!(t["torn_tail_bytes"].as_u64().unwrap() > 0);
}

#[test]
fn the_open_loop_optimum_as_safe_current_is_tordyn_optimizes_and_the_log_has_units() {
    // `safe_current_a = "open-loop-optimum"`: the server computes eq. (5.1)'s optimum at
    // start-up; a NaN reading gets exactly `tordyn optimize`'s current on every damper (same
    // bits), and the start-up line, the log and the log's plot say what it is and in what units.
    let dir = scratch("serve-optimum");
    let control = dir.join("optimum.control.toml");
    std::fs::write(
        &control,
        CONTROL.replace(
            "safe_current_a = 0.0",
            "safe_current_a = \"open-loop-optimum\"",
        ),
    )
    .unwrap();
    let o = tordyn(&["optimize", &model(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let opt: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let want: Vec<f64> = opt["currents"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["current_a"].as_f64().unwrap())
        .collect();
    assert_eq!(want.len(), 2);
    assert!(want.iter().all(|i| *i > 0.0), "{want:?}");
    let log = dir.join("frames.csv");
    let (mut server, addr, line) = serve_with(&control, Some(&log), &["--json-lines"]);
    assert!(line.contains("safe current open-loop-optimum"), "{line}");
    let stream = std::net::TcpStream::connect(&addr).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let mut lines = BufReader::new(stream.try_clone().unwrap()).lines();
    let mut w = stream;
    let send = |w: &mut std::net::TcpStream, v: serde_json::Value| {
        use std::io::Write;
        w.write_all(format!("{v}\n").as_bytes()).unwrap();
    };
    send(
        &mut w,
        serde_json::json!({"type": "hello", "version": 1, "role": "control",
            "sampling_period_s": 1e-3, "dampers": ["MR-damper-1", "MR-damper-2"],
            "sensors": [{"name": "torque-meter-I", "unit": "N m"},
                        {"name": "torque-meter-II", "unit": "N m"}]}),
    );
    let accept: serde_json::Value = serde_json::from_str(&lines.next().unwrap().unwrap()).unwrap();
    assert_eq!(accept["type"], "accept", "{accept}");
    let mut answers = Vec::new();
    for (seq, values) in [(0, [1.0, 2.0]), (1, [f64::NAN, 2.0])] {
        let values: Vec<Option<f64>> = values.iter().map(|v| v.is_finite().then_some(*v)).collect();
        send(
            &mut w,
            serde_json::json!({"type": "measurement", "seq": seq, "time_s": seq as f64 * 1e-3,
                "values": values, "coil_a": [0.0, 0.0]}),
        );
        let a: serde_json::Value = serde_json::from_str(&lines.next().unwrap().unwrap()).unwrap();
        answers.push(a);
    }
    assert_eq!(answers[0]["status"], "ok", "{}", answers[0]);
    assert_eq!(
        answers[1]["status"], "safe-invalid-measurement",
        "{}",
        answers[1]
    );
    let got: Vec<f64> = serde_json::from_value(answers[1]["setpoints_a"].clone()).unwrap();
    assert_eq!(got, want, "the safe current is not tordyn optimize's");
    drop(w);
    server.kill().unwrap();
    let _ = server.wait();
    // The log: the safe current before any frame, every signal's unit, and the plot's axes.
    let text = std::fs::read_to_string(&log).unwrap();
    let safe_row = text.lines().find(|l| l.contains(",safe-current,")).unwrap();
    assert!(
        safe_row.contains(&format!("MR-damper-1={} A", want[0])),
        "{safe_row}"
    );
    let first_exchange = text.lines().position(|l| l.contains(",exchange,")).unwrap();
    let units_row = text.lines().position(|l| l.contains(",units,")).unwrap();
    assert!(units_row < first_exchange);
    let out = dir.join("log");
    let o = tordyn(&["log", log.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let sum: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("log_summary.json")).unwrap()).unwrap();
    assert_eq!(sum["units"]["measured.torque-meter-I"], "N m");
    assert_eq!(sum["units"]["setpoint_a.MR-damper-2"], "A");
    assert_eq!(sum["events"]["safe-current"], 1);
    let stats = std::fs::read_to_string(out.join("log_stats.csv")).unwrap();
    assert!(stats.contains("measured.torque-meter-II,N m,"), "{stats}");
    let svg = std::fs::read_to_string(out.join("log.svg")).unwrap();
    for label in [
        "Torque [N m]",
        "torque-meter-I [N m]",
        "Current [A]",
        "Service time [us]",
    ] {
        assert!(svg.contains(label), "log.svg has no {label:?}");
    }
    // --json: the same summary on standard output, nothing written (issue 33 item 4).
    let o = tordyn(&["log", log.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let printed: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(printed, sum);
}
