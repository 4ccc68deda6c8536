//! The JSON-lines mode of the protocol (`tordyn serve --json-lines`; docs/protocol.md), for
//! talking to the server by hand (`nc 127.0.0.1 7878`): one JSON object per line, each the
//! counterpart of a binary frame. The link translates lines into binary frames and back, so
//! the server runs the very same code in both modes; this mode allocates per frame (it is
//! for debugging, not for the rig's real-time loop).

use std::io::{ErrorKind, Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use serde_json::{json, Value};

use super::frames::{
    decode_monitor, decode_setpoint, decode_text, encode_measurement, Accept, Hello,
    MeasurementHead, SensorDecl,
};
use super::io::{ReadError, ReadOutcome};
use super::protocol::{
    FrameType, ProtocolError, Role, MAX_DAMPERS, MAX_FRAME_BYTES, MAX_SENSORS, PREFIX_BYTES,
};

/// Longest line accepted, bytes.
pub const MAX_LINE_BYTES: usize = 65536;

/// A connection speaking JSON lines, seen as binary frames.
pub struct JsonLink {
    reader: TcpStream,
    writer: TcpStream,
    line: Vec<u8>,
    have: usize,
    started: Option<Instant>,
    frame: Vec<u8>,
    frame_limit: Duration,
}

fn malformed(what: &'static str) -> ReadError {
    ReadError::Protocol(ProtocolError::Malformed(what))
}

impl JsonLink {
    /// A link reading from `reader` and writing to `writer` (two handles of one stream).
    pub fn new(reader: TcpStream, writer: TcpStream, frame_limit: Duration) -> Self {
        JsonLink {
            reader,
            writer,
            line: vec![0; MAX_LINE_BYTES],
            have: 0,
            started: None,
            frame: vec![0; PREFIX_BYTES + MAX_FRAME_BYTES],
            frame_limit,
        }
    }

    /// The stream (for closing it).
    pub fn stream(&mut self) -> &mut TcpStream {
        &mut self.reader
    }

    /// The last line as a binary frame (type byte first).
    pub fn frame(&self) -> &[u8] {
        let n = u32::from_le_bytes([self.frame[0], self.frame[1], self.frame[2], self.frame[3]]);
        &self.frame[PREFIX_BYTES..PREFIX_BYTES + n as usize]
    }

    /// Read one line (bounded in length and time) and translate it.
    pub fn read(&mut self, wait: Option<Duration>) -> Result<ReadOutcome, ReadError> {
        let until = wait.map(|w| Instant::now() + w);
        loop {
            if let Some(end) = self.line[..self.have].iter().position(|b| *b == b'\n') {
                let text = self.line[..end].to_vec();
                self.line.copy_within(end + 1..self.have, 0);
                self.have -= end + 1;
                self.started = (self.have > 0).then(Instant::now);
                if text.iter().all(u8::is_ascii_whitespace) {
                    continue;
                }
                self.translate(&text)?;
                return Ok(ReadOutcome::Frame);
            }
            if self.have == self.line.len() {
                return Err(ReadError::Protocol(ProtocolError::Oversized(self.have)));
            }
            let now = Instant::now();
            let mut limit = until.map(|u| u.saturating_duration_since(now));
            if let Some(s) = self.started {
                let left = (s + self.frame_limit).saturating_duration_since(now);
                if left.is_zero() {
                    return Err(ReadError::Truncated(self.have));
                }
                limit = Some(limit.map_or(left, |l| l.min(left)));
            }
            if limit.is_some_and(|l| l.is_zero()) {
                return Ok(ReadOutcome::Timeout {
                    partial: self.have > 0,
                });
            }
            self.reader
                .set_read_timeout(limit.map(|l| l.max(Duration::from_micros(1))))?;
            match self.reader.read(&mut self.line[self.have..]) {
                Ok(0) if self.have == 0 => return Ok(ReadOutcome::Closed),
                Ok(0) => return Err(ReadError::Truncated(self.have)),
                Ok(n) => {
                    if self.have == 0 {
                        self.started = Some(Instant::now());
                    }
                    self.have += n;
                }
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(e.into()),
            }
        }
    }

    fn translate(&mut self, line: &[u8]) -> Result<(), ReadError> {
        let v: Value = serde_json::from_slice(line).map_err(|_| malformed("a line is not JSON"))?;
        let kind = v
            .get("type")
            .and_then(Value::as_str)
            .ok_or(malformed("no \"type\""))?;
        let out = &mut self.frame;
        match kind {
            "hello" => {
                // Strict (issue 28 item 8): a key of the wrong type, an unknown role or a
                // sensor without its name and unit is malformed, not a default.
                let text = |x: &Value, what: &'static str| -> Result<String, ReadError> {
                    x.as_str().map(str::to_string).ok_or(malformed(what))
                };
                let sensors = v
                    .get("sensors")
                    .and_then(Value::as_array)
                    .ok_or(malformed("a hello needs \"sensors\" (an array)"))?
                    .iter()
                    .take(MAX_SENSORS + 1)
                    .map(|s| {
                        let need = "each sensor needs \"name\" and \"unit\" (strings)";
                        Ok(SensorDecl {
                            name: text(s.get("name").unwrap_or(&Value::Null), need)?,
                            unit: text(s.get("unit").unwrap_or(&Value::Null), need)?,
                        })
                    })
                    .collect::<Result<Vec<_>, ReadError>>()?;
                let dampers = v
                    .get("dampers")
                    .and_then(Value::as_array)
                    .ok_or(malformed("a hello needs \"dampers\" (an array of strings)"))?
                    .iter()
                    .take(MAX_DAMPERS + 1)
                    .map(|d| text(d, "a hello's \"dampers\" are strings"))
                    .collect::<Result<Vec<_>, ReadError>>()?;
                let hello = Hello {
                    version: v
                        .get("version")
                        .and_then(Value::as_u64)
                        .ok_or(malformed("a hello needs \"version\" (an integer)"))?
                        .min(u16::MAX as u64) as u16,
                    role: match v.get("role").and_then(Value::as_str) {
                        Some("monitor") => Role::Monitor,
                        Some("control") => Role::Control,
                        _ => {
                            return Err(malformed(
                                "a hello's \"role\" is \"control\" or \"monitor\"",
                            ))
                        }
                    },
                    sampling_period_s: match v.get("sampling_period_s") {
                        None => 0.0,
                        Some(p) => p
                            .as_f64()
                            .ok_or(malformed("\"sampling_period_s\" is a number"))?,
                    },
                    token: match v.get("token") {
                        None => Vec::new(),
                        Some(t) => text(t, "\"token\" is a string")?.into_bytes(),
                    },
                    sensors,
                    dampers,
                };
                hello.encode(out)?;
            }
            "measurement" => {
                let nums = |key: &str| -> Result<Vec<f64>, ReadError> {
                    let a = v
                        .get(key)
                        .and_then(Value::as_array)
                        .ok_or(malformed("a measurement needs \"values\" and \"coil_a\""))?;
                    if a.len() > MAX_SENSORS.max(MAX_DAMPERS) {
                        return Err(malformed("too many values"));
                    }
                    // null: NaN (JSON has no NaN), judged by the server as any NaN.
                    Ok(a.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect())
                };
                let values = nums("values")?;
                let coil = nums("coil_a")?;
                let valid: Vec<bool> = match v.get("valid") {
                    None => vec![true; values.len()],
                    Some(Value::Array(a)) if a.len() == values.len() => a
                        .iter()
                        .map(|x| {
                            x.as_bool()
                                .ok_or(malformed("\"valid\" flags are true or false"))
                        })
                        .collect::<Result<_, _>>()?,
                    Some(_) => {
                        return Err(malformed(
                            "\"valid\" is an array of true/false, one per value",
                        ))
                    }
                };
                let head = MeasurementHead {
                    seq: v
                        .get("seq")
                        .and_then(Value::as_u64)
                        .ok_or(malformed("a measurement needs \"seq\" (an integer >= 0)"))?,
                    time_s: v
                        .get("time_s")
                        .and_then(Value::as_f64)
                        .ok_or(malformed("a measurement needs \"time_s\" (a number)"))?,
                };
                encode_measurement(out, head, &values, &valid, &coil)?;
            }
            _ => {
                // Any other message is a frame the client may not send: the server says so.
                let t = match kind {
                    "accept" => FrameType::Accept,
                    "refuse" => FrameType::Refuse,
                    "setpoint" => FrameType::SetPoint,
                    "error" => FrameType::Error,
                    "monitor" => FrameType::Monitor,
                    _ => return Err(malformed("unknown \"type\" (hello, measurement)")),
                };
                out[..PREFIX_BYTES].copy_from_slice(&1u32.to_le_bytes());
                out[PREFIX_BYTES] = t as u8;
            }
        }
        Ok(())
    }

    /// Write a binary frame (prefix included) as a JSON line.
    pub fn send(&mut self, frame: &[u8]) -> std::io::Result<()> {
        let line = to_json(frame.get(PREFIX_BYTES..).unwrap_or(&[])).unwrap_or_else(
            |e| json!({"type": "error", "code": e.code() as u16, "message": e.to_string()}),
        );
        let mut text = line.to_string();
        text.push('\n');
        self.writer.write_all(text.as_bytes())
    }
}

/// A server frame (type byte first) as its JSON message.
pub fn to_json(frame: &[u8]) -> Result<Value, ProtocolError> {
    let t = super::protocol::frame_type(frame)?;
    let finite = |x: f64| Some(x).filter(|x| x.is_finite());
    Ok(match t {
        FrameType::Accept => {
            let a = Accept::decode(frame)?;
            json!({"type": "accept", "version": a.version, "strategy": a.strategy,
                   "sampling_period_s": a.sampling_period_s,
                   "sensors": a.sensors.iter().map(|s| json!({"name": s.name, "unit": s.unit})).collect::<Vec<_>>(),
                   "dampers": a.dampers, "diagnostics": a.diagnostics,
                   "initial_setpoints_a": a.initial_setpoints_a})
        }
        FrameType::Refuse | FrameType::Error => {
            let (t, code, text) = decode_text(frame)?;
            if t == FrameType::Refuse {
                json!({"type": "refuse", "code": code, "reason": text})
            } else {
                json!({"type": "error", "code": code, "message": text})
            }
        }
        FrameType::SetPoint => {
            let (nd, ng) = (
                *frame.get(10).ok_or(ProtocolError::Truncated)?,
                *frame.get(11).ok_or(ProtocolError::Truncated)?,
            );
            let (mut sp, mut dg) = (vec![0.0; nd as usize], vec![0.0; ng as usize]);
            let (seq, status) = decode_setpoint(frame, &mut sp, &mut dg)?;
            json!({"type": "setpoint", "seq": seq, "status": status.name(), "setpoints_a": sp,
                   "diagnostics": dg.into_iter().map(finite).collect::<Vec<_>>()})
        }
        FrameType::Monitor => {
            let (ns, nd) = (
                *frame.get(22).ok_or(ProtocolError::Truncated)?,
                *frame.get(23).ok_or(ProtocolError::Truncated)?,
            );
            let (mut v, mut c, mut s) = (
                vec![0.0; ns as usize],
                vec![0.0; nd as usize],
                vec![0.0; nd as usize],
            );
            let (seq, time_s, status, service_ns) = decode_monitor(frame, &mut v, &mut c, &mut s)?;
            json!({"type": "monitor", "seq": seq, "time_s": time_s, "status": status.name(),
                   "service_us": service_ns as f64 / 1000.0,
                   "values": v.into_iter().map(finite).collect::<Vec<_>>(), "coil_a": c, "setpoints_a": s})
        }
        other => return Err(ProtocolError::Unexpected(other)),
    })
}
