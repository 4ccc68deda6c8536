//! Whole frames from a byte stream into one fixed buffer, with time limits (issue 14 items 1
//! and 4): a frame that is not whole within the limit counts as truncated (a slow-drip peer
//! cannot hold a connection open byte by byte), a length prefix above
//! [`MAX_FRAME_BYTES`] is refused before any of its body is read. No allocation after
//! [`FrameReader::new`].

use std::io::{ErrorKind, Read};
use std::time::{Duration, Instant};

use super::protocol::{frame_length, ProtocolError, MAX_FRAME_BYTES, PREFIX_BYTES};

/// What [`FrameReader::read`] got.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReadOutcome {
    /// A whole frame: [`FrameReader::frame`].
    Frame,
    /// Nothing more arrived within the time given; `partial`: part of a frame is pending.
    Timeout { partial: bool },
    /// The peer closed the stream (between frames).
    Closed,
}

/// Why a frame could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("{0}")]
    Protocol(#[from] ProtocolError),
    /// The stream ended inside a frame, or a frame was not whole within its time limit.
    #[error("truncated frame: the stream ended or stalled after {0} bytes of a frame")]
    Truncated(usize),
    #[error("connection error: {0}")]
    Io(#[from] std::io::Error),
}

/// A stream whose read timeout can be set (a `TcpStream`; tests' in-memory streams).
pub trait TimedRead: Read {
    /// Set the timeout of the next reads (None: block).
    fn set_timeout(&mut self, timeout: Option<Duration>) -> std::io::Result<()>;

    /// Wait until the stream has bytes to read or `limit` (None: no limit) has passed, to
    /// the timer's precision rather than the kernel tick's; returns whether it is readable.
    /// None: the stream cannot (the reader then uses [`Self::set_timeout`]).
    fn wait_readable(&mut self, limit: Option<Duration>) -> Option<std::io::Result<bool>> {
        let _ = limit;
        None
    }
}

impl TimedRead for std::net::TcpStream {
    fn set_timeout(&mut self, timeout: Option<Duration>) -> std::io::Result<()> {
        self.set_read_timeout(timeout)
    }

    /// `ppoll` with a nanosecond timeout: a socket's receive timeout counts in kernel ticks
    /// (4 ms here: 1 ms asked came as 8-12 ms), `ppoll`'s is a high-resolution timer (issue
    /// 28 item 4, docs/protocol.md "Fail-safe").
    #[cfg(target_os = "linux")]
    fn wait_readable(&mut self, limit: Option<Duration>) -> Option<std::io::Result<bool>> {
        use std::os::fd::AsRawFd;
        let mut fd = libc::pollfd {
            fd: self.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        let ts = limit.map(|l| libc::timespec {
            tv_sec: l.as_secs().min(i32::MAX as u64) as libc::time_t,
            tv_nsec: l.subsec_nanos() as libc::c_long,
        });
        let ts_ptr = ts
            .as_ref()
            .map_or(std::ptr::null(), |t| t as *const libc::timespec);
        // SAFETY: one valid pollfd for the duration of the call, a valid or null timespec, no
        // signal mask.
        let r = unsafe { libc::ppoll(&mut fd, 1, ts_ptr, std::ptr::null()) };
        if r < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() == ErrorKind::Interrupted {
                return Some(Ok(false));
            }
            return Some(Err(e));
        }
        Some(Ok(r > 0))
    }
}

/// Reads length-prefixed frames one at a time. Each `read` call on the stream asks for as
/// much as the buffer holds, so a frame that arrived whole costs one system call (not one for
/// the prefix and one for the body); bytes of the next frame read with it wait in the buffer.
pub struct FrameReader {
    buf: Vec<u8>,
    /// Start of the current frame in `buf`.
    at: usize,
    /// End of the bytes read.
    have: usize,
    /// The current frame's length (after its prefix), once its prefix is in.
    length: usize,
    done: bool,
    started: Option<Instant>,
    timeout: Option<Option<Duration>>,
    /// Longest time a frame may take from its first byte to its last.
    pub frame_limit: Duration,
    /// The stream is non-blocking: poll it until the time is up instead of setting its read
    /// timeout (a socket's timeout has the kernel's tick as granularity, milliseconds, too
    /// coarse for a deadline of a fraction of a 10 kHz period).
    pub spin: bool,
}

/// Bytes of the largest frame with its prefix.
const WHOLE_FRAME_BYTES: usize = PREFIX_BYTES + MAX_FRAME_BYTES;

/// A socket read timeout rounded up to whole milliseconds: the kernel counts it in ticks
/// anyway, and a value that stays the same from one frame to the next is set once instead of
/// by one `setsockopt` per frame.
fn socket_timeout(limit: Duration) -> Duration {
    let ms = limit.as_nanos().div_ceil(1_000_000).max(1);
    Duration::from_millis(ms.min(u64::MAX as u128) as u64)
}

impl FrameReader {
    /// A reader whose frames must be whole within `frame_limit` of their first byte.
    pub fn new(frame_limit: Duration) -> Self {
        FrameReader {
            // Room for a whole frame after a partial one moved to the front.
            buf: vec![0; 2 * WHOLE_FRAME_BYTES],
            at: 0,
            have: 0,
            length: 0,
            done: false,
            started: None,
            timeout: None,
            frame_limit,
            spin: false,
        }
    }

    /// The last whole frame: its type byte and body (without the prefix).
    pub fn frame(&self) -> &[u8] {
        &self.buf[self.at + PREFIX_BYTES..self.at + PREFIX_BYTES + self.length]
    }

    /// The last whole frame with its prefix (as it came over the wire).
    pub fn raw(&self) -> &[u8] {
        &self.buf[self.at..self.at + PREFIX_BYTES + self.length]
    }

    /// Drop the frame returned last; bytes read beyond it start the next one.
    fn consume(&mut self) {
        self.at += PREFIX_BYTES + self.length;
        self.length = 0;
        self.done = false;
        if self.at == self.have {
            self.at = 0;
            self.have = 0;
            self.started = None;
        } else {
            // Those bytes came with the last read.
            self.started = Some(Instant::now());
            if self.at + WHOLE_FRAME_BYTES > self.buf.len() {
                self.buf.copy_within(self.at..self.have, 0);
                self.have -= self.at;
                self.at = 0;
            }
        }
    }

    /// Read until a frame is whole, the stream closes, or `wait` (None: no limit) passes
    /// without a frame becoming whole.
    pub fn read<S: TimedRead>(
        &mut self,
        stream: &mut S,
        wait: Option<Duration>,
    ) -> Result<ReadOutcome, ReadError> {
        if self.done {
            self.consume();
        }
        let until = wait.map(|w| Instant::now() + w);
        loop {
            let pending = self.have - self.at;
            if self.length == 0 && pending >= PREFIX_BYTES {
                let mut p = [0; PREFIX_BYTES];
                p.copy_from_slice(&self.buf[self.at..self.at + PREFIX_BYTES]);
                self.length = frame_length(p)?;
            }
            if self.length > 0 && pending >= PREFIX_BYTES + self.length {
                self.done = true;
                return Ok(ReadOutcome::Frame);
            }
            let now = Instant::now();
            let mut limit = until.map(|u| u.saturating_duration_since(now));
            if let Some(s) = self.started {
                let left = (s + self.frame_limit).saturating_duration_since(now);
                if left.is_zero() {
                    return Err(ReadError::Truncated(pending));
                }
                limit = Some(limit.map_or(left, |l| l.min(left)));
            }
            if limit.is_some_and(|l| l.is_zero()) {
                return Ok(ReadOutcome::Timeout {
                    partial: pending > 0,
                });
            }
            if !self.spin {
                match stream.wait_readable(limit) {
                    // Nothing yet: the loop finds the time up (or waits the rest).
                    Some(Ok(false)) => continue,
                    Some(Ok(true)) => {
                        // Readable: the read returns at once; no socket timeout is needed.
                        if self.timeout != Some(None) {
                            stream.set_timeout(None)?;
                            self.timeout = Some(None);
                        }
                    }
                    Some(Err(e)) => return Err(e.into()),
                    None => {
                        let limit = limit.map(socket_timeout);
                        if self.timeout != Some(limit) {
                            stream.set_timeout(limit)?;
                            self.timeout = Some(limit);
                        }
                    }
                }
            }
            // Up to the current frame's largest end (within the buffer: `consume` keeps
            // `at + WHOLE_FRAME_BYTES <= buf.len()`), past its actual end when the next
            // frame's bytes are there too; `have` is below that end, or the frame was whole.
            let end = self.at + WHOLE_FRAME_BYTES;
            match stream.read(&mut self.buf[self.have..end]) {
                Ok(0) if pending == 0 => return Ok(ReadOutcome::Closed),
                Ok(0) => return Err(ReadError::Truncated(pending)),
                Ok(n) => {
                    if pending == 0 {
                        self.started = Some(Instant::now());
                    }
                    self.have += n;
                }
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                    if self.spin {
                        std::hint::spin_loop();
                    }
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(e.into()),
            }
        }
    }
}
