//! The simulator as the rig (issue 14 item 3): a [`Controller`] that sends each sample to a
//! `tordyn serve` over TCP and applies its answer. Lock-step: the simulation waits for every
//! answer (deterministic: the in-process run bit for bit). Real time: each sample goes out at
//! its wall-clock instant; an answer not back within the deadline gives the safe current for
//! that sample (the fail-safe, within one period), and when it comes later it is applied at
//! the next sample whose own answer misses too (late policy `apply`) or dropped. A lost link
//! finishes the run on the safe current and says when. Nothing is allocated per sample.

use std::io::Write;
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::time::{Duration, Instant};

use serde::Serialize;

use super::frames::{
    decode_setpoint, decode_text, encode_measurement, Accept, Hello, MeasurementHead,
};
use super::io::{FrameReader, ReadOutcome};
use super::protocol::{
    frame_type, FrameType, Role, Status, MAX_FRAME_BYTES, PREFIX_BYTES, VERSION,
};
use super::session::sensor_decls;
use super::stats::{LatencyHistogram, LatencySummary};
use tordyn_core::control::controller::{Answer, Controller};
use tordyn_core::control::sampled::LoopSettings;
use tordyn_core::control::strategy::Sample;
use tordyn_core::model::Model;

/// How the simulation keeps time with the controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Wait for every answer (deterministic).
    LockStep,
    /// Paced to the wall clock, answers within a deadline.
    RealTime,
}

impl Mode {
    /// The mode as the command line spells it.
    pub fn name(self) -> &'static str {
        match self {
            Mode::LockStep => "lock-step",
            Mode::RealTime => "real-time",
        }
    }
}

/// What becomes of an answer that misses its deadline (real time).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum LatePolicy {
    /// Applied at the next sample whose own answer misses its deadline.
    Apply,
    /// Dropped.
    Drop,
}

/// Settings of a remote controller.
#[derive(Debug, Clone)]
pub struct RemoteSettings {
    pub mode: Mode,
    pub late: LatePolicy,
    /// Real time: how long after a measurement leaves its answer may arrive, s (None: half
    /// the sampling period, leaving the other half to the simulation).
    pub deadline_s: Option<f64>,
    /// Lock-step: the longest wait for one answer before the link counts as lost, s.
    pub lock_step_timeout_s: f64,
    /// Current of every damper when no answer comes, A.
    pub safe_current_a: f64,
    /// The server's shared secret (empty: none).
    pub token: Vec<u8>,
}

impl Default for RemoteSettings {
    fn default() -> Self {
        RemoteSettings {
            mode: Mode::LockStep,
            late: LatePolicy::Drop,
            deadline_s: None,
            lock_step_timeout_s: 5.0,
            safe_current_a: 0.0,
            token: Vec::new(),
        }
    }
}

/// What happened over the link in a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RemoteReport {
    pub mode: Mode,
    pub late_policy: LatePolicy,
    pub deadline_s: f64,
    pub strategy: String,
    /// Samples sent.
    pub samples: u64,
    /// Answers back within their deadline.
    pub on_time: u64,
    /// Answers that came after their deadline.
    pub late: u64,
    /// Late answers applied at a later sample.
    pub late_applied: u64,
    /// Samples whose answer missed its deadline.
    pub missed_deadlines: u64,
    /// Samples that got the safe current (missed answers not covered by a late one, and every
    /// sample after a lost link).
    pub safe_samples: u64,
    /// Answers whose status was a safe current of the server's (silence, invalid input).
    pub server_safe_answers: u64,
    /// Real time: samples the simulation itself sent after their instant plus a period.
    pub simulation_overruns: u64,
    /// Round trip from a measurement's write to its answer's read, us.
    pub latency: LatencySummary,
    /// Time of the last sample answered, s.
    pub last_answer_s: Option<f64>,
    /// Time of the sample at which the link was found lost, s; the run went on from it on
    /// the safe current.
    pub disconnected_at_s: Option<f64>,
    pub disconnect_reason: Option<String>,
}

/// The in-flight ring of send instants (to time late answers).
const IN_FLIGHT: usize = 64;

/// A `tordyn serve` as the loop's controller.
pub struct RemoteController {
    stream: TcpStream,
    reader: FrameReader,
    accept: Accept,
    settings: RemoteSettings,
    deadline: Duration,
    period_s: f64,
    out: Vec<u8>,
    seq: u64,
    sent_at: [Option<Instant>; IN_FLIGHT],
    setpoints: Vec<f64>,
    diagnostics: Vec<f64>,
    late_setpoints: Vec<f64>,
    late_diagnostics: Vec<f64>,
    have_late: bool,
    safe: Vec<f64>,
    start: Option<Instant>,
    histogram: LatencyHistogram,
    report: RemoteReport,
}

fn timeout(s: f64) -> Duration {
    Duration::from_secs_f64(s.clamp(1e-6, 3600.0))
}

impl RemoteController {
    /// Connect to `address` (`HOST:PORT`), send the hello for `model` in the loop `loop_settings`
    /// at the integration step `dt_s`, and wait for the accept (5 s at most). A refusal is an
    /// error with the server's reason.
    ///
    /// A refusal because another client is controlling is retried for up to a second: the
    /// server frees its controller only once it has read the previous client's close, so a
    /// run right after another (`tordyn control` over several scenarios) may find it busy.
    pub fn connect(
        address: &str,
        model: &Model,
        loop_settings: &LoopSettings,
        dt_s: f64,
        settings: RemoteSettings,
    ) -> Result<Self, String> {
        let until = Instant::now() + Duration::from_secs(1);
        loop {
            match Self::attempt(address, model, loop_settings, dt_s, settings.clone()) {
                Err(e) if e.contains("(busy)") && Instant::now() < until => {
                    std::thread::sleep(Duration::from_millis(10));
                }
                r => return r,
            }
        }
    }

    fn attempt(
        address: &str,
        model: &Model,
        loop_settings: &LoopSettings,
        dt_s: f64,
        settings: RemoteSettings,
    ) -> Result<Self, String> {
        let period_s = loop_settings
            .sampling_period_s(model, dt_s)
            .map_err(|e| e.to_string())?;
        let addr: SocketAddr = address
            .to_socket_addrs()
            .map_err(|e| format!("controller address `{address}`: {e}"))?
            .next()
            .ok_or_else(|| format!("controller address `{address}` resolves to nothing"))?;
        let stream = TcpStream::connect_timeout(&addr, Duration::from_secs(5))
            .map_err(|e| format!("cannot connect to the controller at {addr}: {e}"))?;
        stream.set_nodelay(true).map_err(|e| e.to_string())?;
        let hello = Hello {
            version: VERSION,
            role: Role::Control,
            sampling_period_s: period_s,
            token: settings.token.clone(),
            sensors: sensor_decls(model, loop_settings)?,
            dampers: model.dampers.iter().map(|d| d.name.clone()).collect(),
        };
        let mut out = vec![0u8; PREFIX_BYTES + MAX_FRAME_BYTES];
        let n = hello.encode(&mut out).map_err(|e| format!("hello: {e}"))?;
        let mut stream = stream;
        stream
            .write_all(&out[..n])
            .map_err(|e| format!("cannot send the hello: {e}"))?;
        let mut reader = FrameReader::new(Duration::from_secs(5));
        let accept = match reader.read(&mut stream, Some(Duration::from_secs(5))) {
            Ok(ReadOutcome::Frame) => match frame_type(reader.frame()) {
                Ok(FrameType::Accept) => {
                    Accept::decode(reader.frame()).map_err(|e| e.to_string())?
                }
                Ok(FrameType::Refuse | FrameType::Error) => {
                    let (t, code, text) = decode_text(reader.frame()).map_err(|e| e.to_string())?;
                    return Err(if t == FrameType::Refuse {
                        format!(
                            "the controller refused the connection ({}): {text}",
                            super::frames::refuse_name(code)
                        )
                    } else {
                        format!("the controller answered the hello with an error: {text}")
                    });
                }
                Ok(t) => {
                    return Err(format!(
                        "the controller answered the hello with a {t:?} frame"
                    ))
                }
                Err(e) => return Err(format!("the controller's answer: {e}")),
            },
            Ok(ReadOutcome::Timeout { .. }) => {
                return Err("no answer to the hello within 5 s".into())
            }
            Ok(ReadOutcome::Closed) => return Err("the controller closed the connection".into()),
            Err(e) => return Err(format!("the controller's answer: {e}")),
        };
        let nd = model.dampers.len();
        if accept.dampers.len() != nd {
            return Err("the controller's dampers differ from the model's".into());
        }
        let deadline_s = match settings.mode {
            Mode::LockStep => settings.lock_step_timeout_s,
            Mode::RealTime => settings.deadline_s.unwrap_or(0.5 * period_s),
        };
        let ng = accept.diagnostics.len();
        if settings.mode == Mode::RealTime {
            stream.set_nonblocking(true).map_err(|e| e.to_string())?;
            reader.spin = true;
        }
        Ok(RemoteController {
            report: RemoteReport {
                mode: settings.mode,
                late_policy: settings.late,
                deadline_s,
                strategy: accept.strategy.clone(),
                samples: 0,
                on_time: 0,
                late: 0,
                late_applied: 0,
                missed_deadlines: 0,
                safe_samples: 0,
                server_safe_answers: 0,
                simulation_overruns: 0,
                latency: LatencyHistogram::new().summary(),
                last_answer_s: None,
                disconnected_at_s: None,
                disconnect_reason: None,
            },
            deadline: timeout(deadline_s),
            period_s,
            stream,
            reader,
            accept,
            out,
            seq: 0,
            sent_at: [None; IN_FLIGHT],
            setpoints: vec![0.0; nd],
            diagnostics: vec![0.0; ng],
            late_setpoints: vec![0.0; nd],
            late_diagnostics: vec![0.0; ng],
            have_late: false,
            safe: vec![settings.safe_current_a; nd],
            start: None,
            histogram: LatencyHistogram::new(),
            settings,
        })
    }

    /// What the server answered the hello.
    pub fn accept(&self) -> &Accept {
        &self.accept
    }

    /// The counts and the latency distribution of the run so far.
    pub fn report(&self) -> RemoteReport {
        let mut r = self.report.clone();
        r.latency = self.histogram.summary();
        r
    }

    fn lost(&mut self, time_s: f64, reason: String) {
        if self.report.disconnected_at_s.is_none() {
            self.report.disconnected_at_s = Some(time_s);
            self.report.disconnect_reason = Some(reason);
        }
        let _ = self.stream.shutdown(std::net::Shutdown::Both);
    }

    fn safe_current(&mut self, setpoints_a: &mut [f64]) -> Answer {
        setpoints_a.copy_from_slice(&self.safe);
        self.report.safe_samples += 1;
        Answer::SafeCurrent
    }

    /// Wait for the wall-clock instant of a sample (real time): sleep while far, then spin.
    fn pace(&mut self, time_s: f64) {
        let start = *self.start.get_or_insert_with(Instant::now);
        let due = start + Duration::from_secs_f64(time_s.max(0.0));
        let now = Instant::now();
        if now > due + Duration::from_secs_f64(self.period_s) {
            self.report.simulation_overruns += 1;
            return;
        }
        if let Some(ahead) = due.checked_duration_since(now) {
            if ahead > Duration::from_micros(1500) {
                std::thread::sleep(ahead - Duration::from_micros(1000));
            }
            while Instant::now() < due {
                std::hint::spin_loop();
            }
        }
    }
}

impl Controller for RemoteController {
    fn name(&self) -> String {
        self.accept.strategy.clone()
    }

    fn diagnostic_names(&self) -> Vec<String> {
        self.accept.diagnostics.clone()
    }

    /// The server resets its strategy when the connection opens: one controller per run.
    fn reset(&mut self) {
        self.start = None;
    }

    /// The server's initial set-points (a version-2 accept; a version-1 server's are not
    /// known: the loop settings' then).
    fn initial_current_a(&self) -> Option<Vec<f64>> {
        (!self.accept.initial_setpoints_a.is_empty())
            .then(|| self.accept.initial_setpoints_a.clone())
    }

    fn update(
        &mut self,
        sample: &Sample<'_>,
        setpoints_a: &mut [f64],
        diagnostics: &mut [f64],
    ) -> Answer {
        if self.report.disconnected_at_s.is_some() {
            return self.safe_current(setpoints_a);
        }
        if self.settings.mode == Mode::RealTime {
            self.pace(sample.time_s);
        }
        let seq = self.seq;
        self.seq += 1;
        self.report.samples += 1;
        let head = MeasurementHead {
            seq,
            time_s: sample.time_s,
        };
        let n = match encode_measurement(
            &mut self.out,
            head,
            sample.measured,
            sample.valid,
            sample.coil_current_a,
        ) {
            Ok(n) => n,
            Err(e) => {
                self.lost(sample.time_s, format!("measurement frame: {e}"));
                return self.safe_current(setpoints_a);
            }
        };
        // The round trip starts before the write: a write to loopback can wake the server and
        // see its answer back before this thread runs again.
        let sent = Instant::now();
        if let Err(e) = self.stream.write_all(&self.out[..n]) {
            self.lost(sample.time_s, format!("cannot send: {e}"));
            return self.safe_current(setpoints_a);
        }
        self.sent_at[(seq as usize) % IN_FLIGHT] = Some(sent);
        let until = sent + self.deadline;
        loop {
            let wait = until.saturating_duration_since(Instant::now());
            let outcome = if wait.is_zero() {
                Ok(ReadOutcome::Timeout { partial: false })
            } else {
                self.reader.read(&mut self.stream, Some(wait))
            };
            match outcome {
                Ok(ReadOutcome::Frame) => {
                    let frame = self.reader.frame();
                    let got = match frame_type(frame) {
                        Ok(FrameType::SetPoint) => {
                            decode_setpoint(frame, &mut self.setpoints, &mut self.diagnostics)
                                .map_err(|e| e.to_string())
                        }
                        Ok(FrameType::Error) => Err(decode_text(frame).map_or_else(
                            |e| e.to_string(),
                            |t| format!("the controller's error: {}", t.2),
                        )),
                        Ok(t) => Err(format!("unexpected {t:?} frame from the controller")),
                        Err(e) => Err(e.to_string()),
                    };
                    let (answer_seq, status) = match got {
                        Ok(x) => x,
                        Err(reason) => {
                            self.lost(sample.time_s, reason);
                            return self.safe_current(setpoints_a);
                        }
                    };
                    if answer_seq > seq {
                        self.lost(
                            sample.time_s,
                            format!("answer to sample {answer_seq} before it was sent"),
                        );
                        return self.safe_current(setpoints_a);
                    }
                    if status == Status::SafeSilent {
                        // The server's own watchdog: not an answer to a sample.
                        continue;
                    }
                    if let Some(t) = self.sent_at[(answer_seq as usize) % IN_FLIGHT].take() {
                        self.histogram.record_ns(t.elapsed().as_nanos() as u64);
                    }
                    if status != Status::Ok {
                        self.report.server_safe_answers += 1;
                    }
                    // An answer read after its deadline is late even if it is this sample's.
                    if answer_seq < seq || Instant::now() > until {
                        self.report.late += 1;
                        if self.settings.late == LatePolicy::Apply {
                            self.late_setpoints.copy_from_slice(&self.setpoints);
                            self.late_diagnostics.copy_from_slice(&self.diagnostics);
                            self.have_late = true;
                        }
                        if answer_seq < seq {
                            continue;
                        }
                        self.report.missed_deadlines += 1;
                        if self.settings.late == LatePolicy::Apply {
                            self.have_late = false;
                            self.report.late_applied += 1;
                            setpoints_a.copy_from_slice(&self.setpoints);
                            diagnostics.copy_from_slice(&self.diagnostics);
                            return Answer::SetPoints;
                        }
                        return self.safe_current(setpoints_a);
                    }
                    self.report.on_time += 1;
                    self.report.last_answer_s = Some(sample.time_s);
                    self.have_late = false;
                    setpoints_a.copy_from_slice(&self.setpoints);
                    diagnostics.copy_from_slice(&self.diagnostics);
                    return Answer::SetPoints;
                }
                Ok(ReadOutcome::Timeout { .. }) => {
                    if self.settings.mode == Mode::LockStep {
                        let reason =
                            format!("no answer within {} s", self.settings.lock_step_timeout_s);
                        self.lost(sample.time_s, reason);
                        return self.safe_current(setpoints_a);
                    }
                    self.report.missed_deadlines += 1;
                    if self.have_late {
                        self.have_late = false;
                        self.report.late_applied += 1;
                        setpoints_a.copy_from_slice(&self.late_setpoints);
                        diagnostics.copy_from_slice(&self.late_diagnostics);
                        return Answer::SetPoints;
                    }
                    return self.safe_current(setpoints_a);
                }
                Ok(ReadOutcome::Closed) => {
                    self.lost(sample.time_s, "the controller closed the connection".into());
                    return self.safe_current(setpoints_a);
                }
                Err(e) => {
                    self.lost(sample.time_s, e.to_string());
                    return self.safe_current(setpoints_a);
                }
            }
        }
    }
}
