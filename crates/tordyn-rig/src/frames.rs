//! The frames of the protocol (docs/protocol.md): the hello and the accept as owned values
//! (once per connection), the measurement, set-point and monitor frames straight between the
//! caller's slices and a byte buffer (every frame, no allocation).

use super::protocol::{
    FrameType, ProtocolError, Reader, RefuseCode, Role, Status, Writer, MAGIC, MAX_DAMPERS,
    MAX_DIAGNOSTICS, MAX_NAME_BYTES, MAX_SENSORS, OLDEST_VERSION, VERSION,
};

/// A sensor as a hello declares it.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorDecl {
    pub name: String,
    /// Its unit as text: `N m`, `rad` or `rad/s`.
    pub unit: String,
}

/// The client's opening frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Hello {
    pub version: u16,
    pub role: Role,
    /// The client's sampling period, s.
    pub sampling_period_s: f64,
    /// The shared secret (empty: none), at most 255 bytes.
    pub token: Vec<u8>,
    /// The sensors of every measurement frame, in their order.
    pub sensors: Vec<SensorDecl>,
    /// The dampers whose coil currents the measurement frames report and whose set-points the
    /// answers carry, in their order.
    pub dampers: Vec<String>,
}

fn check_name(s: &str, what: &'static str) -> Result<(), ProtocolError> {
    if s.is_empty() || s.len() > MAX_NAME_BYTES {
        return Err(ProtocolError::Malformed(what));
    }
    Ok(())
}

impl Hello {
    /// Encode into `out` (at least the frame's length); the frame's length in bytes.
    pub fn encode(&self, out: &mut [u8]) -> Result<usize, ProtocolError> {
        let mut w = Writer::new(out, FrameType::Hello)?;
        w.bytes(&MAGIC)?;
        w.u16(self.version)?;
        w.u8(self.role as u8)?;
        w.f64(self.sampling_period_s)?;
        w.count(self.sensors.len(), MAX_SENSORS, "more than 64 sensors")?;
        w.count(self.dampers.len(), MAX_DAMPERS, "more than 16 dampers")?;
        w.count(
            self.token.len(),
            MAX_NAME_BYTES,
            "token longer than 255 bytes",
        )?;
        w.bytes(&self.token)?;
        for s in &self.sensors {
            w.name(&s.name)?;
            w.name(&s.unit)?;
        }
        for d in &self.dampers {
            w.name(d)?;
        }
        Ok(w.finish())
    }

    /// Decode a hello frame (type byte first). The magic and the version are checked before
    /// anything else: a peer of another version gets [`ProtocolError::Version`].
    pub fn decode(frame: &[u8]) -> Result<Self, ProtocolError> {
        let mut r = Reader::new(frame);
        expect(&mut r, FrameType::Hello)?;
        let mut magic = [0; 4];
        for m in &mut magic {
            *m = r.u8()?;
        }
        if magic != MAGIC {
            return Err(ProtocolError::Malformed(
                "the hello does not start with `TDYN`",
            ));
        }
        let version = r.u16()?;
        if !(OLDEST_VERSION..=VERSION).contains(&version) {
            return Err(ProtocolError::Version { found: version });
        }
        let role = match r.u8()? {
            0 => Role::Control,
            1 => Role::Monitor,
            _ => {
                return Err(ProtocolError::Malformed(
                    "unknown role (0 control, 1 monitor)",
                ))
            }
        };
        let sampling_period_s = r.finite("sampling period is not finite")?;
        if sampling_period_s <= 0.0 {
            return Err(ProtocolError::Malformed("sampling period must be > 0 s"));
        }
        let (ns, nd) = (r.u8()? as usize, r.u8()? as usize);
        if ns > MAX_SENSORS || nd > MAX_DAMPERS {
            return Err(ProtocolError::Malformed(
                "more than 64 sensors or 16 dampers",
            ));
        }
        let nt = r.u8()? as usize;
        let mut token = Vec::with_capacity(nt);
        for _ in 0..nt {
            token.push(r.u8()?);
        }
        let mut sensors = Vec::with_capacity(ns);
        for _ in 0..ns {
            let name = r.name()?;
            check_name(name, "empty sensor name")?;
            let unit = r.name()?;
            sensors.push(SensorDecl {
                name: name.to_string(),
                unit: unit.to_string(),
            });
        }
        let mut dampers = Vec::with_capacity(nd);
        for _ in 0..nd {
            let name = r.name()?;
            check_name(name, "empty damper name")?;
            dampers.push(name.to_string());
        }
        r.end()?;
        Ok(Hello {
            version,
            role,
            sampling_period_s,
            token,
            sensors,
            dampers,
        })
    }
}

/// The server's answer to a hello it serves: what every later frame carries.
#[derive(Debug, Clone, PartialEq)]
pub struct Accept {
    pub version: u16,
    /// The strategy the server runs (its kind's name, as `Strategy::name`).
    pub strategy: String,
    /// The sampling period the server's strategy was built for, s.
    pub sampling_period_s: f64,
    pub sensors: Vec<SensorDecl>,
    pub dampers: Vec<String>,
    /// Names of the strategy's diagnostic signals, in the set-point frames' order.
    pub diagnostics: Vec<String>,
    /// The current each damper's amplifier holds before the first set-point, A (version 2;
    /// empty in a version-1 accept, which has no field for it).
    pub initial_setpoints_a: Vec<f64>,
}

impl Accept {
    /// Encode into `out`; the frame's length in bytes.
    pub fn encode(&self, out: &mut [u8]) -> Result<usize, ProtocolError> {
        let mut w = Writer::new(out, FrameType::Accept)?;
        w.u16(self.version)?;
        w.name(&self.strategy)?;
        w.f64(self.sampling_period_s)?;
        w.count(self.sensors.len(), MAX_SENSORS, "more than 64 sensors")?;
        w.count(self.dampers.len(), MAX_DAMPERS, "more than 16 dampers")?;
        w.count(
            self.diagnostics.len(),
            MAX_DIAGNOSTICS,
            "more than 32 diagnostics",
        )?;
        for s in &self.sensors {
            w.name(&s.name)?;
            w.name(&s.unit)?;
        }
        for d in self.dampers.iter().chain(&self.diagnostics) {
            w.name(d)?;
        }
        if self.version >= 2 {
            if self.initial_setpoints_a.len() != self.dampers.len() {
                return Err(ProtocolError::Malformed(
                    "a version-2 accept carries one initial set-point per damper",
                ));
            }
            for &i in &self.initial_setpoints_a {
                w.f64(i)?;
            }
        }
        Ok(w.finish())
    }

    /// This accept as a peer speaking `version` reads it (a version-1 accept has no initial
    /// set-points).
    pub fn for_version(&self, version: u16) -> Accept {
        let mut a = self.clone();
        a.version = version.min(self.version);
        if a.version < 2 {
            a.initial_setpoints_a.clear();
        }
        a
    }

    /// Decode an accept frame.
    pub fn decode(frame: &[u8]) -> Result<Self, ProtocolError> {
        let mut r = Reader::new(frame);
        expect(&mut r, FrameType::Accept)?;
        let version = r.u16()?;
        if !(OLDEST_VERSION..=VERSION).contains(&version) {
            return Err(ProtocolError::Version { found: version });
        }
        let strategy = r.name()?.to_string();
        let sampling_period_s = r.finite("sampling period is not finite")?;
        let (ns, nd, ng) = (r.u8()? as usize, r.u8()? as usize, r.u8()? as usize);
        if ns > MAX_SENSORS || nd > MAX_DAMPERS || ng > MAX_DIAGNOSTICS {
            return Err(ProtocolError::Malformed(
                "too many sensors, dampers or diagnostics",
            ));
        }
        let mut sensors = Vec::with_capacity(ns);
        for _ in 0..ns {
            let name = r.name()?.to_string();
            let unit = r.name()?.to_string();
            sensors.push(SensorDecl { name, unit });
        }
        let mut names = |n: usize| -> Result<Vec<String>, ProtocolError> {
            (0..n).map(|_| r.name().map(str::to_string)).collect()
        };
        let dampers = names(nd)?;
        let diagnostics = names(ng)?;
        let initial_setpoints_a = if version >= 2 {
            (0..nd)
                .map(|_| r.finite("an initial set-point is not finite"))
                .collect::<Result<Vec<_>, _>>()?
        } else {
            Vec::new()
        };
        r.end()?;
        Ok(Accept {
            version,
            strategy,
            sampling_period_s,
            sensors,
            dampers,
            diagnostics,
            initial_setpoints_a,
        })
    }
}

fn expect(r: &mut Reader<'_>, kind: FrameType) -> Result<(), ProtocolError> {
    let t = FrameType::from_byte(r.u8()?)?;
    if t != kind {
        return Err(ProtocolError::Unexpected(t));
    }
    Ok(())
}

/// A refusal or an error frame: (code, reason).
pub fn encode_text(
    out: &mut [u8],
    kind: FrameType,
    code: u16,
    text: &str,
) -> Result<usize, ProtocolError> {
    let mut w = Writer::new(out, kind)?;
    w.u16(code)?;
    w.text(text)?;
    Ok(w.finish())
}

/// Decode a refusal or an error frame: its type, code and text.
pub fn decode_text(frame: &[u8]) -> Result<(FrameType, u16, &str), ProtocolError> {
    let mut r = Reader::new(frame);
    let t = FrameType::from_byte(r.u8()?)?;
    if !matches!(t, FrameType::Refuse | FrameType::Error) {
        return Err(ProtocolError::Unexpected(t));
    }
    let code = r.u16()?;
    let text = r.text()?;
    r.end()?;
    Ok((t, code, text))
}

/// A refusal's code as its name (for messages).
pub fn refuse_name(code: u16) -> &'static str {
    match code {
        c if c == RefuseCode::Sensors as u16 => "sensors",
        c if c == RefuseCode::Dampers as u16 => "dampers",
        c if c == RefuseCode::SamplingPeriod as u16 => "sampling period",
        c if c == RefuseCode::Token as u16 => "token",
        c if c == RefuseCode::Busy as u16 => "busy",
        _ => "unknown",
    }
}

/// One measurement frame's fields.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasurementHead {
    /// Sequence number: strictly increasing over a connection.
    pub seq: u64,
    /// Sampling instant, s (finite).
    pub time_s: f64,
}

/// Encode a measurement frame; its length. `values` and `valid` per sensor, `coil_a` per
/// damper (the amplifier's actual current).
pub fn encode_measurement(
    out: &mut [u8],
    head: MeasurementHead,
    values: &[f64],
    valid: &[bool],
    coil_a: &[f64],
) -> Result<usize, ProtocolError> {
    let mut w = Writer::new(out, FrameType::Measurement)?;
    w.u64(head.seq)?;
    w.f64(head.time_s)?;
    w.count(values.len(), MAX_SENSORS, "more than 64 sensors")?;
    w.count(coil_a.len(), MAX_DAMPERS, "more than 16 dampers")?;
    for &v in values {
        w.f64(v)?;
    }
    for k in 0..values.len() {
        w.u8(valid.get(k).copied().unwrap_or(true) as u8)?;
    }
    for &i in coil_a {
        w.f64(i)?;
    }
    Ok(w.finish())
}

/// Decode a measurement frame into the caller's slices, whose lengths are the hello's counts
/// (a frame with other counts is malformed). Sensor values may be NaN (the server judges
/// them); the time and the coil currents must be finite.
pub fn decode_measurement(
    frame: &[u8],
    values: &mut [f64],
    valid: &mut [bool],
    coil_a: &mut [f64],
) -> Result<MeasurementHead, ProtocolError> {
    let mut r = Reader::new(frame);
    expect(&mut r, FrameType::Measurement)?;
    let seq = r.u64()?;
    let time_s = r.finite("the measurement time is not finite")?;
    let (ns, nd) = (r.u8()? as usize, r.u8()? as usize);
    if ns != values.len() || nd != coil_a.len() || valid.len() != ns {
        return Err(ProtocolError::Malformed(
            "sensor or damper count differs from the hello's",
        ));
    }
    for v in values.iter_mut() {
        *v = r.f64()?;
    }
    for v in valid.iter_mut() {
        *v = match r.u8()? {
            0 => false,
            1 => true,
            _ => return Err(ProtocolError::Malformed("a valid flag is neither 0 nor 1")),
        };
    }
    for i in coil_a.iter_mut() {
        *i = r.finite("a coil current is not finite")?;
    }
    r.end()?;
    Ok(MeasurementHead { seq, time_s })
}

/// Encode a set-point frame; its length.
pub fn encode_setpoint(
    out: &mut [u8],
    seq: u64,
    status: Status,
    setpoints_a: &[f64],
    diagnostics: &[f64],
) -> Result<usize, ProtocolError> {
    let mut w = Writer::new(out, FrameType::SetPoint)?;
    w.u64(seq)?;
    w.u8(status as u8)?;
    w.count(setpoints_a.len(), MAX_DAMPERS, "more than 16 dampers")?;
    w.count(
        diagnostics.len(),
        MAX_DIAGNOSTICS,
        "more than 32 diagnostics",
    )?;
    for &i in setpoints_a.iter().chain(diagnostics) {
        w.f64(i)?;
    }
    Ok(w.finish())
}

/// Decode a set-point frame into the caller's slices (lengths: the accept's counts). The
/// set-points must be finite; the diagnostics may be anything the strategy computed.
pub fn decode_setpoint(
    frame: &[u8],
    setpoints_a: &mut [f64],
    diagnostics: &mut [f64],
) -> Result<(u64, Status), ProtocolError> {
    let mut r = Reader::new(frame);
    expect(&mut r, FrameType::SetPoint)?;
    let seq = r.u64()?;
    let status = Status::from_byte(r.u8()?)?;
    let (nd, ng) = (r.u8()? as usize, r.u8()? as usize);
    if nd != setpoints_a.len() || ng != diagnostics.len() {
        return Err(ProtocolError::Malformed(
            "damper or diagnostic count differs from the accept's",
        ));
    }
    for i in setpoints_a.iter_mut() {
        *i = r.finite("a set-point is not finite")?;
    }
    for g in diagnostics.iter_mut() {
        *g = r.f64()?;
    }
    r.end()?;
    Ok((seq, status))
}

/// One exchange as a monitor sees it: the measurement, the answer and the server's time
/// spent, ns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exchange<'a> {
    pub seq: u64,
    pub time_s: f64,
    pub status: Status,
    /// From the measurement's last byte read to the answer's first byte written, ns.
    pub service_ns: u32,
    pub values: &'a [f64],
    pub coil_a: &'a [f64],
    pub setpoints_a: &'a [f64],
}

/// Encode a monitor frame; its length.
pub fn encode_monitor(out: &mut [u8], x: &Exchange<'_>) -> Result<usize, ProtocolError> {
    let mut w = Writer::new(out, FrameType::Monitor)?;
    w.u64(x.seq)?;
    w.f64(x.time_s)?;
    w.u8(x.status as u8)?;
    w.u32(x.service_ns)?;
    w.count(x.values.len(), MAX_SENSORS, "more than 64 sensors")?;
    w.count(x.coil_a.len(), MAX_DAMPERS, "more than 16 dampers")?;
    if x.setpoints_a.len() != x.coil_a.len() {
        return Err(ProtocolError::Malformed("one set-point per damper"));
    }
    for &v in x.values.iter().chain(x.coil_a).chain(x.setpoints_a) {
        w.f64(v)?;
    }
    Ok(w.finish())
}

/// Decode a monitor frame into the caller's buffers (lengths: the accept's counts); returns
/// (seq, time_s, status, service_ns).
pub fn decode_monitor(
    frame: &[u8],
    values: &mut [f64],
    coil_a: &mut [f64],
    setpoints_a: &mut [f64],
) -> Result<(u64, f64, Status, u32), ProtocolError> {
    let mut r = Reader::new(frame);
    expect(&mut r, FrameType::Monitor)?;
    let seq = r.u64()?;
    let time_s = r.f64()?;
    let status = Status::from_byte(r.u8()?)?;
    let service_ns = r.u32()?;
    let (ns, nd) = (r.u8()? as usize, r.u8()? as usize);
    if ns != values.len() || nd != coil_a.len() || nd != setpoints_a.len() {
        return Err(ProtocolError::Malformed("counts differ from the accept's"));
    }
    for v in values
        .iter_mut()
        .chain(coil_a.iter_mut())
        .chain(setpoints_a.iter_mut())
    {
        *v = r.f64()?;
    }
    r.end()?;
    Ok((seq, time_s, status, service_ns))
}
