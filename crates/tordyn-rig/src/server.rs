//! The TCP server of `tordyn serve` (issue 14 items 1, 2 and 4): one thread per connection
//! (at most [`ServerConfig::max_connections`]), one controlling client at a time, read-only
//! monitor clients beside it. Every protocol violation gets an error frame and closes that
//! connection only; the others go on. Loopback by default; any other address needs a token.
//!
//! **Slots.** The rig's controller always gets in (issue 28 item 2): monitors take at most
//! `max_connections - 2` slots, so the controller and one more connection always have room;
//! a connection that has not yet sent its hello holds its slot only until a newer connection
//! needs it (the oldest such is closed then, and the log says so), and at most
//! [`ServerConfig::hello_limit`] in any case. A client that stops reading its answers is
//! dropped after [`ServerConfig::send_limit`] (item 3): the controller is free again.
//!
//! **Per peer** (the peer's IP address): one address holds at most
//! [`ServerConfig::max_monitors_per_peer`] monitors (by default one fewer than all the monitor
//! slots, so another host can always watch), and when a newcomer needs a slot held by a
//! connection before its hello, the victim is the oldest such connection of the address with
//! the most of them: a host that floods the server with silent connections closes its own.
//!
//! The per-frame path (read a measurement, run the strategy, write the answer, log it, copy it
//! to the monitors) allocates nothing: fixed buffers, a bounded channel per monitor.

use std::collections::VecDeque;
use std::io::Write;
use std::net::{IpAddr, Ipv4Addr, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use super::frames::{encode_monitor, encode_setpoint, encode_text, Exchange, Hello};
use super::io::{FrameReader, ReadError, ReadOutcome};
use super::json::JsonLink;
use super::log::{ExchangeRow, FrameLog};
use super::monitor::Snapshot;
use super::protocol::{
    frame_type, ErrorCode, FrameType, ProtocolError, Role, MAX_FRAME_BYTES, PREFIX_BYTES,
};
use super::session::Session;

/// Settings of a server.
#[derive(Debug, Clone)]
pub struct ServerConfig {
    pub listen: SocketAddr,
    /// The shared secret every hello must carry (required off loopback).
    pub token: Option<Vec<u8>>,
    /// JSON lines instead of binary frames (for debugging by hand; allocates per frame).
    pub json_lines: bool,
    /// Most simultaneous connections (controlling and monitors); more are refused.
    pub max_connections: usize,
    /// Most monitors from one IP address (None: one fewer than the monitor slots,
    /// `max_connections - 2`, and at least one).
    pub max_monitors_per_peer: Option<usize>,
    /// Periods of silence after which the controller commands the safe current.
    pub silent_periods: u32,
    /// Longest a frame (the hello included) may take from its first byte to its last.
    pub frame_limit: Duration,
    /// Longest a new connection may take to send its hello.
    pub hello_limit: Duration,
    /// Longest one answer (or monitor frame) may take to be sent: a client that stops reading
    /// fills its socket buffers, and then is dropped after this long.
    pub send_limit: Duration,
    /// Poll the controlling connection without sleeping (binary frames only): the thread
    /// keeps one core busy while a controller is connected, and in exchange a frame is
    /// answered without the scheduler's wake-up latency (tens of microseconds on this
    /// machine's idle cores, most of a 10 kHz period).
    pub busy_poll: bool,
    /// Pin the controlling connection's thread to this processor while it serves
    /// ([`crate::affinity`]); a failure is logged and the thread runs unpinned.
    pub controller_cpu: Option<usize>,
}

impl ServerConfig {
    /// Defaults for `listen`: no token, binary, 8 connections, 10 silent periods, 1 s per
    /// frame, 1 s for the hello, 1 s per send.
    pub fn new(listen: SocketAddr) -> Self {
        ServerConfig {
            listen,
            token: None,
            json_lines: false,
            max_connections: 8,
            max_monitors_per_peer: None,
            silent_periods: tordyn_core::control::file::DEFAULT_SILENT_PERIODS,
            frame_limit: Duration::from_secs(1),
            hello_limit: Duration::from_secs(1),
            send_limit: Duration::from_secs(1),
            busy_poll: false,
            controller_cpu: None,
        }
    }
}

/// Refuse a bind off loopback without a token (before anything listens).
pub fn check_bind(listen: &SocketAddr, token: Option<&[u8]>) -> Result<(), String> {
    if !listen.ip().is_loopback() && token.is_none_or(|t| t.is_empty()) {
        return Err(format!(
            "refusing to listen on {listen} without --token: any address but loopback \
             (127.0.0.1, ::1) needs a shared secret that every client's hello must carry"
        ));
    }
    if token.is_some_and(|t| t.len() > super::protocol::MAX_NAME_BYTES) {
        return Err("the token must be at most 255 bytes".into());
    }
    Ok(())
}

/// What the server's threads share.
pub(crate) struct Shared {
    pub(crate) session: Mutex<Session>,
    /// What a hello is judged against (outside the session's lock, which the controlling
    /// connection holds for its whole run).
    accept: super::frames::Accept,
    token: Option<Vec<u8>>,
    controlling: AtomicBool,
    connections: AtomicUsize,
    slots: Mutex<Slots>,
    next_id: AtomicU64,
    /// Each monitor's connection id and channel (removed when it leaves).
    monitors: Mutex<Vec<(u64, SyncSender<MonitorFrame>)>>,
    pub(crate) log: Option<FrameLog>,
    pub(crate) snapshot: Mutex<Snapshot>,
    config: ServerConfig,
    stop: AtomicBool,
}

/// A connection still before its hello: its id, a handle to close it, and whether it still
/// counts in [`Shared::connections`] (whoever clears the flag gives the slot back).
struct Pending {
    id: u64,
    peer: IpAddr,
    stream: TcpStream,
    counted: Arc<AtomicBool>,
}

/// Who holds the slots besides the controller (module doc).
#[derive(Default)]
struct Slots {
    /// Connections before their hello, oldest first.
    pending: VecDeque<Pending>,
    monitors: usize,
    /// Monitors per peer address (few addresses: a short list).
    monitors_by_peer: Vec<(IpAddr, usize)>,
}

impl Slots {
    /// Which pending connection a newcomer's slot is taken from: the oldest of the address
    /// with the most pending connections (module doc).
    fn victim(&self) -> Option<usize> {
        let count = |ip: IpAddr| self.pending.iter().filter(|p| p.peer == ip).count();
        let mut best: Option<(usize, usize)> = None;
        for (k, p) in self.pending.iter().enumerate() {
            let n = count(p.peer);
            // Oldest first: a later one of the same count does not replace it.
            if best.is_none_or(|(_, m)| n > m) {
                best = Some((k, n));
            }
        }
        best.map(|(k, _)| k)
    }
}

impl Shared {
    /// Most monitors at once: two slots stay for the controller and a newcomer.
    fn max_monitors(&self) -> usize {
        self.config.max_connections.saturating_sub(2)
    }

    /// Most monitors from one address ([`ServerConfig::max_monitors_per_peer`]).
    fn max_monitors_per_peer(&self) -> usize {
        self.config
            .max_monitors_per_peer
            .unwrap_or_else(|| self.max_monitors().saturating_sub(1).max(1))
    }

    fn event(&self, id: u64, event: &str, detail: &str) {
        if let Some(l) = &self.log {
            l.event(id, event, detail);
        }
    }

    /// Give a slot to a new connection `id`: a free one, else the oldest connection still
    /// before its hello is closed for it; None when every slot is the controller's or a
    /// monitor's (then the newcomer is refused).
    fn admit(&self, id: u64, stream: &TcpStream) -> Option<Arc<AtomicBool>> {
        let mut slots = self.slots.lock().ok()?;
        if self.connections.load(Ordering::SeqCst) >= self.config.max_connections {
            let victim = slots.victim()?;
            let oldest = slots.pending.remove(victim)?;
            let _ = oldest.stream.shutdown(std::net::Shutdown::Both);
            if oldest.counted.swap(false, Ordering::SeqCst) {
                self.connections.fetch_sub(1, Ordering::SeqCst);
            }
            self.event(
                oldest.id,
                "evicted",
                "closed before its hello: a newer connection needed its slot",
            );
        }
        let counted = Arc::new(AtomicBool::new(true));
        self.connections.fetch_add(1, Ordering::SeqCst);
        if let Ok(handle) = stream.try_clone() {
            slots.pending.push_back(Pending {
                id,
                peer: peer_ip(stream),
                stream: handle,
                counted: counted.clone(),
            });
        }
        Some(counted)
    }

    /// Give back a connection's slot, once (whoever clears `counted` first).
    fn release_slot(&self, counted: &AtomicBool) {
        if counted.swap(false, Ordering::SeqCst) {
            self.connections.fetch_sub(1, Ordering::SeqCst);
        }
    }

    /// The connection `id` has sent its hello (or ended): it no longer waits in line.
    fn hello_received(&self, id: u64) {
        if let Ok(mut slots) = self.slots.lock() {
            slots.pending.retain(|p| p.id != id);
        }
    }

    /// Take a monitor's slot, or say why not.
    fn take_monitor_slot(&self, peer: IpAddr) -> Result<(), String> {
        let mut slots = self
            .slots
            .lock()
            .map_err(|_| "server state poisoned".to_string())?;
        if slots.monitors >= self.max_monitors() {
            return Err(format!(
                "too many monitors (at most {} with --max-connections {}: two slots stay for \
                 the controller and a newcomer)",
                self.max_monitors(),
                self.config.max_connections
            ));
        }
        let per_peer = self.max_monitors_per_peer();
        let k = match slots
            .monitors_by_peer
            .iter()
            .position(|(ip, _)| *ip == peer)
        {
            Some(k) => k,
            None => {
                slots.monitors_by_peer.push((peer, 0));
                slots.monitors_by_peer.len() - 1
            }
        };
        if slots.monitors_by_peer[k].1 >= per_peer {
            return Err(format!(
                "too many monitors from {peer} (at most {per_peer} per address, \
                 --max-monitors-per-peer: the other monitor slots stay for other hosts)"
            ));
        }
        slots.monitors_by_peer[k].1 += 1;
        slots.monitors += 1;
        Ok(())
    }

    fn release_monitor_slot(&self, peer: IpAddr) {
        if let Ok(mut slots) = self.slots.lock() {
            slots.monitors = slots.monitors.saturating_sub(1);
            if let Some(k) = slots
                .monitors_by_peer
                .iter()
                .position(|(ip, _)| *ip == peer)
            {
                slots.monitors_by_peer[k].1 -= 1;
                if slots.monitors_by_peer[k].1 == 0 {
                    slots.monitors_by_peer.swap_remove(k);
                }
            }
        }
    }
}

/// A monitor frame on its way to a monitor's thread.
type MonitorFrame = ([u8; MONITOR_FRAME_BYTES], usize);
const MONITOR_FRAME_BYTES: usize = 1024;
/// How often an idle monitor's connection is checked for its peer having left.
const MONITOR_POLL: Duration = Duration::from_millis(20);
/// Frames a slow monitor may lag behind before frames are dropped for it.
const MONITOR_QUEUE: usize = 256;

/// A bound server.
pub struct Server {
    listener: TcpListener,
    shared: Arc<Shared>,
}

impl Server {
    /// Bind `config.listen` (refused off loopback without a token) for `session`.
    pub fn bind(
        config: ServerConfig,
        session: Session,
        log: Option<FrameLog>,
    ) -> Result<Self, String> {
        check_bind(&config.listen, config.token.as_deref())?;
        let listener = TcpListener::bind(config.listen)
            .map_err(|e| format!("cannot listen on {}: {e}", config.listen))?;
        let mut snapshot = Snapshot::new(session.accept());
        snapshot.safe_current_a = session.safe_current_a().to_vec();
        snapshot.safe_current_source = session.safe_current_source().to_string();
        Ok(Server {
            listener,
            shared: Arc::new(Shared {
                accept: session.accept().clone(),
                token: session.token().map(<[u8]>::to_vec),
                session: Mutex::new(session),
                controlling: AtomicBool::new(false),
                connections: AtomicUsize::new(0),
                slots: Mutex::new(Slots::default()),
                next_id: AtomicU64::new(1),
                monitors: Mutex::new(Vec::new()),
                log,
                snapshot: Mutex::new(snapshot),
                config,
                stop: AtomicBool::new(false),
            }),
        })
    }

    /// The address it listens on (the port chosen for port 0).
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.listener.local_addr()
    }

    /// The live state the monitoring page shows.
    pub fn live(&self) -> super::monitor::Live {
        super::monitor::Live(self.shared.clone())
    }

    /// Serve until [`ServerHandle::stop`] (never returns for a plain `run`).
    pub fn run(&self) {
        for stream in self.listener.incoming() {
            if self.shared.stop.load(Ordering::SeqCst) {
                break;
            }
            let Ok(stream) = stream else { continue };
            let shared = self.shared.clone();
            let id = shared.next_id.fetch_add(1, Ordering::SeqCst);
            let Some(counted) = shared.admit(id, &stream) else {
                let peer = stream
                    .peer_addr()
                    .map_or_else(|_| "?".to_string(), |a| a.to_string());
                shared.event(
                    id,
                    "refuse",
                    &format!("{peer}: too many connections (the controller and monitors)"),
                );
                let mut s = stream;
                let _ = s.set_write_timeout(Some(shared.config.send_limit));
                let _ = send_error(
                    &mut s,
                    ErrorCode::TooManyConnections,
                    "too many connections",
                );
                continue;
            };
            let release = counted.clone();
            let spawned = std::thread::Builder::new()
                .name("tordyn-serve-connection".into())
                .spawn(move || {
                    connection(&shared, stream, id, &counted);
                    shared.hello_received(id);
                    if counted.swap(false, Ordering::SeqCst) {
                        shared.connections.fetch_sub(1, Ordering::SeqCst);
                    }
                });
            if spawned.is_err() {
                self.shared.hello_received(id);
                if release.swap(false, Ordering::SeqCst) {
                    self.shared.connections.fetch_sub(1, Ordering::SeqCst);
                }
            }
        }
    }

    /// Serve on a thread of its own (tests, the benchmark).
    pub fn spawn(self) -> ServerHandle {
        let addr = self.local_addr().ok();
        let shared = self.shared.clone();
        let thread = std::thread::spawn(move || self.run());
        ServerHandle {
            addr,
            shared,
            thread: Some(thread),
        }
    }
}

/// A server running on its own thread.
pub struct ServerHandle {
    addr: Option<SocketAddr>,
    shared: Arc<Shared>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl ServerHandle {
    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr.expect("a bound listener has an address")
    }

    /// Stop accepting (connections already open finish on their own).
    pub fn stop(mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        if let Some(a) = self.addr {
            let _ = TcpStream::connect(a);
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }

    /// The monitors' channels held (one per monitor connected).
    pub fn monitor_channels(&self) -> usize {
        self.shared.monitors.lock().map_or(0, |m| m.len())
    }

    /// The number of exchanges answered so far.
    pub fn exchanges(&self) -> u64 {
        self.shared.snapshot.lock().map_or(0, |s| s.exchanges)
    }
}

/// Write all of `frame` to `stream` before `limit` has passed, or fail with `TimedOut`.
fn send_within(stream: &mut TcpStream, frame: &[u8], limit: Duration) -> std::io::Result<()> {
    use std::io::ErrorKind;
    let deadline = Instant::now() + limit;
    let mut rest = frame;
    while !rest.is_empty() {
        match stream.write(rest) {
            Ok(0) => return Err(ErrorKind::WriteZero.into()),
            Ok(n) => rest = &rest[n..],
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                if Instant::now() >= deadline {
                    return Err(ErrorKind::TimedOut.into());
                }
                std::thread::yield_now();
            }
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

fn send_error(stream: &mut TcpStream, code: ErrorCode, text: &str) -> std::io::Result<()> {
    let mut buf = [0u8; PREFIX_BYTES + 1100];
    if let Ok(n) = encode_text(&mut buf, FrameType::Error, code as u16, text) {
        stream.write_all(&buf[..n])?;
    }
    Ok(())
}

/// A connection's byte stream, binary or JSON lines (translated to binary frames).
pub(crate) enum Link {
    Binary(FrameReader, TcpStream),
    Json(Box<JsonLink>),
}

impl Link {
    fn read(&mut self, wait: Option<Duration>) -> Result<ReadOutcome, ReadError> {
        match self {
            Link::Binary(r, s) => r.read(s, wait),
            Link::Json(j) => j.read(wait),
        }
    }
    fn frame(&self) -> &[u8] {
        match self {
            Link::Binary(r, _) => r.frame(),
            Link::Json(j) => j.frame(),
        }
    }
    /// Send a whole frame within `limit` (a nonblocking stream is retried until then; a
    /// blocking one has the same write timeout): a client that stops reading gets
    /// `TimedOut` instead of wedging the server.
    fn send(&mut self, frame: &[u8], limit: Duration) -> std::io::Result<()> {
        match self {
            Link::Binary(_, s) => send_within(s, frame, limit),
            Link::Json(j) => j.send(frame),
        }
    }
    /// Close after a last frame so that the peer gets it: end our side, then read and
    /// discard what the peer still sends for a moment (closing with unread input would
    /// reset the connection, and a reset can discard the last frame before the peer reads
    /// it).
    fn linger(&mut self) {
        let s = match self {
            Link::Binary(_, s) => s,
            Link::Json(j) => j.stream(),
        };
        let _ = s.shutdown(std::net::Shutdown::Write);
        let until = Instant::now() + Duration::from_millis(100);
        let mut sink = [0u8; 4096];
        while let Some(left) = until.checked_duration_since(Instant::now()) {
            let _ = s.set_read_timeout(Some(left.max(Duration::from_millis(1))));
            match std::io::Read::read(s, &mut sink) {
                Ok(0) => break,
                Ok(_) => {}
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) => {}
                Err(_) => break,
            }
        }
    }
}

fn connection(shared: &Shared, stream: TcpStream, id: u64, counted: &AtomicBool) {
    let _ = stream.set_nodelay(true);
    let _ = stream.set_write_timeout(Some(shared.config.send_limit));
    let peer = stream
        .peer_addr()
        .map_or_else(|_| "?".to_string(), |a| a.to_string());
    let ip = peer_ip(&stream);
    let cfg = &shared.config;
    let mut link = if cfg.json_lines {
        match stream.try_clone() {
            Ok(w) => Link::Json(Box::new(JsonLink::new(stream, w, cfg.frame_limit))),
            Err(_) => return,
        }
    } else {
        Link::Binary(FrameReader::new(cfg.frame_limit), stream)
    };
    serve(shared, &mut link, id, (&peer, ip), counted);
    // The slot is free before the linger: a connection on its way out holds none.
    shared.release_slot(counted);
    // After the controlling flag is released: a client that saw the close may reconnect.
    link.linger();
}

/// The exchange of one connection, from its hello to its close.
/// `peer`: the peer's address as the log writes it, and its IP (the per-peer counts').
fn serve(
    shared: &Shared,
    link: &mut Link,
    id: u64,
    (peer, peer_ip): (&str, IpAddr),
    counted: &AtomicBool,
) {
    let cfg = &shared.config;
    let log = |event: &str, detail: &str| {
        if let Some(l) = &shared.log {
            l.event(id, event, detail);
        }
    };
    let mut out = [0u8; PREFIX_BYTES + MAX_FRAME_BYTES];
    let fail = |link: &mut Link, out: &mut [u8], e: &ReadError| {
        // Free the slot before the peer can see the error and reconnect.
        shared.release_slot(counted);
        let (code, text) = match e {
            ReadError::Protocol(p) => (p.code(), p.to_string()),
            ReadError::Truncated(_) => (ErrorCode::Truncated, e.to_string()),
            ReadError::Io(_) => (ErrorCode::Malformed, e.to_string()),
        };
        if let Ok(n) = encode_text(out, FrameType::Error, code as u16, &text) {
            let _ = link.send(&out[..n], cfg.send_limit);
        }
        log("error", &text);
    };
    // The hello.
    let read = link.read(Some(cfg.hello_limit));
    shared.hello_received(id);
    let hello = match read {
        Ok(ReadOutcome::Frame) => match Hello::decode(link.frame()) {
            Ok(h) => h,
            Err(p) => return fail(link, &mut out, &ReadError::Protocol(p)),
        },
        Ok(ReadOutcome::Timeout { .. }) => {
            // Error code 8, as documented (it was sent as 2, truncated).
            shared.release_slot(counted);
            let text = format!(
                "no hello within {} s of the connection",
                cfg.hello_limit.as_secs_f64()
            );
            if let Ok(n) = encode_text(&mut out, FrameType::Error, ErrorCode::Timeout as u16, &text)
            {
                let _ = link.send(&out[..n], cfg.send_limit);
            }
            return log("error", &text);
        }
        Ok(ReadOutcome::Closed) => return log("close", &format!("{peer} before its hello")),
        Err(e) => return fail(link, &mut out, &e),
    };
    log(
        "hello",
        &format!(
            "{peer} role={} sampling_period_s={:e} sensors={} dampers={}",
            hello.role.name(),
            hello.sampling_period_s,
            hello.sensors.len(),
            hello.dampers.len()
        ),
    );
    let refuse = |link: &mut Link, out: &mut [u8], code: super::protocol::RefuseCode, why: &str| {
        shared.release_slot(counted);
        if let Ok(n) = encode_text(out, FrameType::Refuse, code as u16, why) {
            let _ = link.send(&out[..n], cfg.send_limit);
        }
        log("refuse", why);
    };
    let accept = &shared.accept;
    if let Some((code, why)) = super::session::judge(accept, shared.token.as_deref(), &hello) {
        return refuse(link, &mut out, code, &why);
    }
    if hello.role == Role::Monitor {
        if let Err(why) = shared.take_monitor_slot(peer_ip) {
            return refuse(link, &mut out, super::protocol::RefuseCode::Busy, &why);
        }
    }
    if hello.role == Role::Control
        && shared
            .controlling
            .compare_exchange(false, true, Ordering::SeqCst, Ordering::SeqCst)
            .is_err()
    {
        let why = "another client is controlling (one at a time; connect as a monitor to watch)";
        return refuse(link, &mut out, super::protocol::RefuseCode::Busy, why);
    }
    let give_back = || match hello.role {
        Role::Control => shared.controlling.store(false, Ordering::SeqCst),
        Role::Monitor => shared.release_monitor_slot(peer_ip),
    };
    match accept.for_version(hello.version).encode(&mut out) {
        Ok(n) => {
            if link.send(&out[..n], cfg.send_limit).is_err() {
                return give_back();
            }
        }
        Err(e) => {
            give_back();
            return log("error", &e.to_string());
        }
    }
    log("accept", &format!("{peer} as {}", hello.role.name()));
    match hello.role {
        Role::Monitor => {
            monitor(shared, link, id);
            shared.release_monitor_slot(peer_ip);
        }
        Role::Control => {
            control(shared, link, &hello, id, &mut out, &fail);
            shared.controlling.store(false, Ordering::SeqCst);
        }
    }
}

/// Serve the controlling client until it closes or breaks the protocol.
fn control(
    shared: &Shared,
    link: &mut Link,
    hello: &Hello,
    id: u64,
    out: &mut [u8],
    fail: &dyn Fn(&mut Link, &mut [u8], &ReadError),
) {
    let Ok(mut session) = shared.session.lock() else {
        return;
    };
    session.begin(hello);
    if let Some(cpu) = shared.config.controller_cpu {
        // The connection's own thread, which ends with it: nothing to undo.
        if let Err(e) = crate::affinity::pin_current_thread(cpu) {
            if let Some(l) = &shared.log {
                l.event(id, "error", &e);
            }
        }
    }
    if shared.config.busy_poll {
        if let Link::Binary(reader, stream) = link {
            if stream.set_nonblocking(true).is_ok() {
                reader.spin = true;
            }
        }
    }
    let silence = Duration::from_secs_f64(
        (hello.sampling_period_s * shared.config.silent_periods as f64).clamp(1e-4, 3600.0),
    );
    let mut silent = false;
    let mut monitor_buf = [0u8; MONITOR_FRAME_BYTES];
    loop {
        let outcome = match link.read(Some(silence)) {
            Ok(o) => o,
            Err(e) => return fail(link, out, &e),
        };
        let received = Instant::now();
        let (seq, status) = match outcome {
            ReadOutcome::Frame => match frame_type(link.frame()) {
                Ok(FrameType::Measurement) => match session.measurement(link.frame()) {
                    Ok(r) => {
                        silent = false;
                        if r.1 == super::protocol::Status::SafeStrategy {
                            shared.event(
                                id,
                                "strategy-reset",
                                "the strategy's state or set-point was not finite: reset, \
                                 safe current for this sample",
                            );
                        }
                        r
                    }
                    Err(p) => return fail(link, out, &ReadError::Protocol(p)),
                },
                Ok(t) => {
                    return fail(
                        link,
                        out,
                        &ReadError::Protocol(ProtocolError::Unexpected(t)),
                    )
                }
                Err(p) => return fail(link, out, &ReadError::Protocol(p)),
            },
            ReadOutcome::Timeout { partial: true } => continue,
            ReadOutcome::Timeout { partial: false } => {
                let seq = session.silence();
                if !silent {
                    if let Some(l) = &shared.log {
                        l.event(
                            id,
                            "silent",
                            "no measurement for the configured periods: safe current",
                        );
                    }
                    if let Ok(mut s) = shared.snapshot.lock() {
                        s.status = super::protocol::Status::SafeSilent;
                    }
                }
                silent = true;
                (seq, super::protocol::Status::SafeSilent)
            }
            ReadOutcome::Closed => {
                if let Some(l) = &shared.log {
                    l.event(id, "close", "the controlling client closed the connection");
                }
                return;
            }
        };
        let n = match encode_setpoint(
            out,
            seq,
            status,
            session.setpoints_a(),
            session.diagnostics(),
        ) {
            Ok(n) => n,
            Err(p) => return fail(link, out, &ReadError::Protocol(p)),
        };
        if let Err(e) = link.send(&out[..n], shared.config.send_limit) {
            let why = if e.kind() == std::io::ErrorKind::TimedOut {
                format!(
                    "dropped: the client did not take its answer within {} s (it stopped \
                     reading); the controller is free",
                    shared.config.send_limit.as_secs_f64()
                )
            } else {
                "the answer could not be sent (connection lost)".to_string()
            };
            if let Some(l) = &shared.log {
                l.event(id, "close", &why);
            }
            return;
        }
        let service_ns = received.elapsed().as_nanos() as u64;
        if status == super::protocol::Status::SafeSilent {
            continue;
        }
        if let Some(l) = &shared.log {
            l.exchange(&ExchangeRow {
                connection: id,
                seq,
                time_s: session.last_time_s(),
                status,
                service_ns,
                values: session.values(),
                valid: session.valid(),
                coil_a: session.coil_a(),
                setpoints_a: session.setpoints_a(),
                diagnostics: session.diagnostics(),
            });
        }
        let x = Exchange {
            seq,
            time_s: session.last_time_s(),
            status,
            service_ns: service_ns.min(u32::MAX as u64) as u32,
            values: session.values(),
            coil_a: session.coil_a(),
            setpoints_a: session.setpoints_a(),
        };
        if let Ok(mut s) = shared.snapshot.lock() {
            s.record(&x);
        }
        publish(shared, &x, &mut monitor_buf);
    }
}

/// Copy an exchange to every monitor (dropped for a monitor whose queue is full).
fn publish(shared: &Shared, x: &Exchange<'_>, buf: &mut [u8; MONITOR_FRAME_BYTES]) {
    let Ok(mut monitors) = shared.monitors.lock() else {
        return;
    };
    if monitors.is_empty() {
        return;
    }
    let Ok(n) = encode_monitor(buf, x) else {
        return;
    };
    monitors.retain(|(_, m)| !matches!(m.try_send((*buf, n)), Err(TrySendError::Disconnected(_))));
}

/// Feed a monitor until it closes (anything it sends is a protocol error).
fn monitor(shared: &Shared, link: &mut Link, id: u64) {
    let (tx, rx): (SyncSender<MonitorFrame>, Receiver<MonitorFrame>) = sync_channel(MONITOR_QUEUE);
    if let Ok(mut m) = shared.monitors.lock() {
        m.push((id, tx));
    }
    loop {
        // A monitor that left is noticed within this long (its slot then frees).
        match rx.recv_timeout(MONITOR_POLL) {
            Ok((buf, n)) => {
                if link.send(&buf[..n], shared.config.send_limit).is_err() {
                    break;
                }
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                // A monitor only listens: a closed or talking peer ends it.
                match link.read(Some(Duration::from_micros(1))) {
                    Ok(ReadOutcome::Timeout { partial: false }) => {}
                    _ => break,
                }
                if shared.stop.load(Ordering::SeqCst) {
                    break;
                }
            }
            Err(_) => break,
        }
    }
    // Its channel goes with it, whether or not an exchange came to find it closed (a
    // monitor leaving an idle server kept its 256-frame queue, 262 KB, for good).
    if let Ok(mut m) = shared.monitors.lock() {
        m.retain(|(other, _)| *other != id);
    }
    if let Some(l) = &shared.log {
        l.event(id, "close", "monitor left");
    }
}

/// The IP address of a connection's peer (unspecified when the socket cannot say: such
/// connections share one count).
fn peer_ip(stream: &TcpStream) -> IpAddr {
    stream
        .peer_addr()
        .map_or(IpAddr::V4(Ipv4Addr::UNSPECIFIED), |a| a.ip())
}
