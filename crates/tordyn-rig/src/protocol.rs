//! The wire protocol between a rig (or tordyn's simulator) and `tordyn serve`, version
//! [`VERSION`], laid out byte by byte in docs/protocol.md: little-endian, every frame a `u32`
//! length of what follows, a type byte and a body. Encoding writes into a caller's buffer and
//! decoding reads from one, so the per-frame path (measurement in, set-points out) allocates
//! nothing; only the hello and the accept (once per connection) build owned strings.
//!
//! Every decoding error is a [`ProtocolError`] (never a panic): the server answers it with an
//! error frame and closes that connection.

/// Newest protocol version this build speaks (the hello's and the accept's). Version 2's
/// accept adds the strategy's initial set-points (the current it holds before its first
/// answer), so that a lock-step run over TCP starts where the in-process one does.
pub const VERSION: u16 = 2;
/// Oldest version still served: a version-1 hello gets a version-1 accept.
pub const OLDEST_VERSION: u16 = 1;
/// The first four bytes of a hello's body: the stream speaks this protocol.
pub const MAGIC: [u8; 4] = *b"TDYN";
/// Largest length prefix accepted (type byte and body), bytes: bounds every buffer.
pub const MAX_FRAME_BYTES: usize = 8192;
/// Bytes of the length prefix.
pub const PREFIX_BYTES: usize = 4;
/// Most sensors a hello may declare.
pub const MAX_SENSORS: usize = 64;
/// Most dampers a hello may declare.
pub const MAX_DAMPERS: usize = 16;
/// Most diagnostic signals a strategy may report.
pub const MAX_DIAGNOSTICS: usize = 32;
/// Longest name, unit or token, bytes (a `u8` length).
pub const MAX_NAME_BYTES: usize = 255;
/// Longest reason of a refusal or an error, bytes.
pub const MAX_TEXT_BYTES: usize = 1024;

/// Frame types (the byte after the length prefix).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum FrameType {
    Hello = 1,
    Accept = 2,
    Refuse = 3,
    Measurement = 4,
    SetPoint = 5,
    Error = 6,
    Monitor = 7,
}

impl FrameType {
    pub(crate) fn from_byte(b: u8) -> Result<Self, ProtocolError> {
        Ok(match b {
            1 => FrameType::Hello,
            2 => FrameType::Accept,
            3 => FrameType::Refuse,
            4 => FrameType::Measurement,
            5 => FrameType::SetPoint,
            6 => FrameType::Error,
            7 => FrameType::Monitor,
            other => return Err(ProtocolError::Malformed(unknown_type(other))),
        })
    }
}

fn unknown_type(b: u8) -> &'static str {
    match b {
        0 => "frame type 0 is not a frame type (1-7)",
        _ => "unknown frame type (allowed: 1-7)",
    }
}

/// Role a client asks for in its hello.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Sends measurements and applies the set-points (one at a time).
    Control = 0,
    /// Receives a copy of every exchange ([`FrameType::Monitor`]), sends nothing more.
    Monitor = 1,
}

impl Role {
    /// The role as the JSON lines and the log write it.
    pub fn name(self) -> &'static str {
        match self {
            Role::Control => "control",
            Role::Monitor => "monitor",
        }
    }
}

/// The controller's status in a set-point frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Status {
    /// The strategy's set-points.
    Ok = 0,
    /// The safe current: the client was silent for the configured number of periods (sent
    /// unsolicited, echoing the last sequence number received).
    SafeSilent = 1,
    /// The safe current: a measurement was NaN or outside its declared range.
    SafeInvalidMeasurement = 2,
    /// The safe current: the strategy returned a non-finite set-point.
    SafeStrategy = 3,
}

impl Status {
    /// The status of a status byte.
    pub fn from_byte(b: u8) -> Result<Self, ProtocolError> {
        Ok(match b {
            0 => Status::Ok,
            1 => Status::SafeSilent,
            2 => Status::SafeInvalidMeasurement,
            3 => Status::SafeStrategy,
            _ => return Err(ProtocolError::Malformed("unknown status (allowed: 0-3)")),
        })
    }

    /// Short name, as the log and the monitoring page write it.
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::SafeSilent => "safe-silent",
            Status::SafeInvalidMeasurement => "safe-invalid-measurement",
            Status::SafeStrategy => "safe-strategy",
        }
    }
}

/// Codes of an error frame (the connection is closed after it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u16)]
pub enum ErrorCode {
    Malformed = 1,
    Truncated = 2,
    Oversized = 3,
    OutOfOrder = 4,
    Version = 5,
    Unexpected = 6,
    TooManyConnections = 7,
    Timeout = 8,
}

/// Codes of a refusal (the hello was well formed, the server cannot serve it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u16)]
pub enum RefuseCode {
    Sensors = 1,
    Dampers = 2,
    SamplingPeriod = 3,
    Token = 4,
    Busy = 5,
}

/// What is wrong with bytes read from the network.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProtocolError {
    #[error("malformed frame: {0}")]
    Malformed(&'static str),
    #[error("truncated frame: the body ends before its fields")]
    Truncated,
    #[error("frame of {0} bytes exceeds the limit of {MAX_FRAME_BYTES} bytes")]
    Oversized(usize),
    #[error("out-of-order frame: sequence number {found} after {last}")]
    OutOfOrder { last: u64, found: u64 },
    #[error(
        "protocol version {found} is not supported (this build speaks {OLDEST_VERSION}-{VERSION})"
    )]
    Version { found: u16 },
    #[error("unexpected frame type {0:?} at this point of the exchange")]
    Unexpected(FrameType),
}

impl ProtocolError {
    /// The error frame's code for this error.
    pub fn code(&self) -> ErrorCode {
        match self {
            ProtocolError::Malformed(_) => ErrorCode::Malformed,
            ProtocolError::Truncated => ErrorCode::Truncated,
            ProtocolError::Oversized(_) => ErrorCode::Oversized,
            ProtocolError::OutOfOrder { .. } => ErrorCode::OutOfOrder,
            ProtocolError::Version { .. } => ErrorCode::Version,
            ProtocolError::Unexpected(_) => ErrorCode::Unexpected,
        }
    }
}

/// The length in a prefix, checked against [`MAX_FRAME_BYTES`] (and > 0: a frame has a type).
pub fn frame_length(prefix: [u8; PREFIX_BYTES]) -> Result<usize, ProtocolError> {
    let n = u32::from_le_bytes(prefix) as usize;
    if n == 0 {
        return Err(ProtocolError::Malformed(
            "length 0 (a frame has at least its type byte)",
        ));
    }
    if n > MAX_FRAME_BYTES {
        return Err(ProtocolError::Oversized(n));
    }
    Ok(n)
}

/// The type of a frame (its first byte after the prefix).
pub fn frame_type(frame: &[u8]) -> Result<FrameType, ProtocolError> {
    let b = *frame.first().ok_or(ProtocolError::Truncated)?;
    FrameType::from_byte(b)
}

/// Little-endian reader over a frame's body: every read checks the bounds.
pub(crate) struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    pub(crate) fn new(bytes: &'a [u8]) -> Self {
        Reader { bytes, at: 0 }
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], ProtocolError> {
        let end = self.at.checked_add(n).ok_or(ProtocolError::Truncated)?;
        let s = self
            .bytes
            .get(self.at..end)
            .ok_or(ProtocolError::Truncated)?;
        self.at = end;
        Ok(s)
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], ProtocolError> {
        let mut a = [0; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }

    pub(crate) fn u8(&mut self) -> Result<u8, ProtocolError> {
        Ok(self.take(1)?[0])
    }
    pub(crate) fn u16(&mut self) -> Result<u16, ProtocolError> {
        Ok(u16::from_le_bytes(self.array()?))
    }
    pub(crate) fn u32(&mut self) -> Result<u32, ProtocolError> {
        Ok(u32::from_le_bytes(self.array()?))
    }
    pub(crate) fn u64(&mut self) -> Result<u64, ProtocolError> {
        Ok(u64::from_le_bytes(self.array()?))
    }
    pub(crate) fn f64(&mut self) -> Result<f64, ProtocolError> {
        Ok(f64::from_le_bytes(self.array()?))
    }
    /// A finite f64.
    pub(crate) fn finite(&mut self, what: &'static str) -> Result<f64, ProtocolError> {
        let x = self.f64()?;
        if x.is_finite() {
            Ok(x)
        } else {
            Err(ProtocolError::Malformed(what))
        }
    }
    /// A name: `u8` length, then that many bytes of UTF-8.
    pub(crate) fn name(&mut self) -> Result<&'a str, ProtocolError> {
        let n = self.u8()? as usize;
        std::str::from_utf8(self.take(n)?)
            .map_err(|_| ProtocolError::Malformed("name is not UTF-8"))
    }
    /// A text: `u16` length (at most [`MAX_TEXT_BYTES`]), then UTF-8.
    pub(crate) fn text(&mut self) -> Result<&'a str, ProtocolError> {
        let n = self.u16()? as usize;
        if n > MAX_TEXT_BYTES {
            return Err(ProtocolError::Malformed("text longer than 1024 bytes"));
        }
        std::str::from_utf8(self.take(n)?)
            .map_err(|_| ProtocolError::Malformed("text is not UTF-8"))
    }
    /// The body must end here.
    pub(crate) fn end(&self) -> Result<(), ProtocolError> {
        if self.at == self.bytes.len() {
            Ok(())
        } else {
            Err(ProtocolError::Malformed("bytes after the last field"))
        }
    }
}

/// Little-endian writer into a fixed buffer; starts with room for the length prefix, which
/// [`Self::finish`] fills in.
pub(crate) struct Writer<'a> {
    out: &'a mut [u8],
    at: usize,
}

impl<'a> Writer<'a> {
    pub(crate) fn new(out: &'a mut [u8], kind: FrameType) -> Result<Self, ProtocolError> {
        let mut w = Writer {
            out,
            at: PREFIX_BYTES,
        };
        w.put(&[kind as u8])?;
        Ok(w)
    }
    fn put(&mut self, b: &[u8]) -> Result<(), ProtocolError> {
        let end = self.at + b.len();
        if end > self.out.len() || end - PREFIX_BYTES > MAX_FRAME_BYTES {
            return Err(ProtocolError::Oversized(end - PREFIX_BYTES));
        }
        self.out[self.at..end].copy_from_slice(b);
        self.at = end;
        Ok(())
    }
    pub(crate) fn u8(&mut self, x: u8) -> Result<(), ProtocolError> {
        self.put(&[x])
    }
    pub(crate) fn u16(&mut self, x: u16) -> Result<(), ProtocolError> {
        self.put(&x.to_le_bytes())
    }
    pub(crate) fn u32(&mut self, x: u32) -> Result<(), ProtocolError> {
        self.put(&x.to_le_bytes())
    }
    pub(crate) fn u64(&mut self, x: u64) -> Result<(), ProtocolError> {
        self.put(&x.to_le_bytes())
    }
    pub(crate) fn f64(&mut self, x: f64) -> Result<(), ProtocolError> {
        self.put(&x.to_le_bytes())
    }
    pub(crate) fn bytes(&mut self, b: &[u8]) -> Result<(), ProtocolError> {
        self.put(b)
    }
    /// A count of at most `max` (<= 255) as one byte; `what` is the refusal's text beyond it.
    pub(crate) fn count(
        &mut self,
        n: usize,
        max: usize,
        what: &'static str,
    ) -> Result<(), ProtocolError> {
        if n > max {
            return Err(ProtocolError::Malformed(what));
        }
        self.u8(n as u8)
    }
    pub(crate) fn name(&mut self, s: &str) -> Result<(), ProtocolError> {
        if s.len() > MAX_NAME_BYTES {
            return Err(ProtocolError::Malformed("name longer than 255 bytes"));
        }
        self.u8(s.len() as u8)?;
        self.put(s.as_bytes())
    }
    pub(crate) fn text(&mut self, s: &str) -> Result<(), ProtocolError> {
        // Cut at a character boundary: an error's text is informative, never refused.
        let mut n = s.len().min(MAX_TEXT_BYTES);
        while !s.is_char_boundary(n) {
            n -= 1;
        }
        self.u16(n as u16)?;
        self.put(&s.as_bytes()[..n])
    }
    /// Fill in the prefix; the frame's whole length (prefix included), bytes.
    pub(crate) fn finish(self) -> usize {
        let n = (self.at - PREFIX_BYTES) as u32;
        self.out[..PREFIX_BYTES].copy_from_slice(&n.to_le_bytes());
        self.at
    }
}
