//! The register of every measurement (paper sec. 2: "monitor and register all results of
//! measurements"; issue 14 item 2): a CSV log with one row per exchange (the measurement
//! frame in and the set-point frame out) and one per event (hello, refusal, error, silence,
//! close), docs/protocol.md "The log".
//!
//! Each row is formatted into a reused buffer and written with one `write` call right after
//! the answer has gone out, so a server killed at any moment (SIGKILL included) leaves a file
//! of whole rows up to the last exchange, at most followed by one torn row, which
//! [`read_log`] leaves out and reports. Floats are written in the shortest form that reads
//! back to the same bits.
//!
//! **A failing disk** (issue 28 item 6): a write that fails (a full filesystem) is cut back to
//! the last whole row, so no row is ever torn or glued to the next; the rows lost are counted
//! ([`LogHealth`], `/state.json`'s `log`), said on stderr when the losing starts, and said in
//! the log itself by a `log-lost` event when writing works again. **Size**: at
//! [`DEFAULT_MAX_LOG_BYTES`] (about an hour at 1 kHz) the file is closed and renamed to the
//! next free `FILE.1`, `FILE.2`, ... and a new one begun with its own header, so every file
//! reads on its own. **Sync**: a thread of its own calls `fdatasync` once a second (not the
//! connection's thread, which must not wait on the disk): a machine that loses power loses at
//! most the last second.

use std::fmt::Write as _;
use std::fs::File;
use std::io::{Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use super::frames::Accept;
use super::protocol::Status;

/// Largest log file before it is rotated, bytes: 1 GiB, about an hour of a 1 kHz loop.
pub const DEFAULT_MAX_LOG_BYTES: u64 = 1 << 30;

/// Where the log's rows go: a file, or a test's sink that fails on purpose.
pub trait LogSink: Send {
    /// Write all of `bytes` (a failure may have written part of them).
    fn write_all(&mut self, bytes: &[u8]) -> std::io::Result<()>;
    /// Cut back to the first `len` bytes (the whole rows), the next write going there.
    fn truncate(&mut self, len: u64) -> std::io::Result<()>;
}

impl LogSink for File {
    fn write_all(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        std::io::Write::write_all(self, bytes)
    }
    fn truncate(&mut self, len: u64) -> std::io::Result<()> {
        self.set_len(len)?;
        self.seek(SeekFrom::Start(len)).map(|_| ())
    }
}

/// What the log has lost and done, for the status page and the operator.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct LogHealth {
    /// Rows written (header rows included).
    pub rows: u64,
    /// Rows that could not be written (each cut back: none torn).
    pub lost_rows: u64,
    /// The last write error, if any.
    pub last_error: Option<String>,
    /// Files closed at the size cap.
    pub rotations: u64,
}

struct LogState {
    sink: Box<dyn LogSink>,
    buf: String,
    /// Bytes of whole rows in the current file.
    len: u64,
    /// Rows lost since the last one written (said by a `log-lost` event once writing works).
    losing: u64,
    health: LogHealth,
    /// The file (None for a test's sink), its first rows (header, start, units) for each new
    /// file, and its size cap.
    path: Option<PathBuf>,
    preamble: String,
    max_bytes: u64,
    /// The file the sync thread syncs (replaced at a rotation).
    syncing: Arc<Mutex<Option<File>>>,
}

/// The log file of a server, shared by its connections.
pub struct FrameLog {
    state: Mutex<LogState>,
    columns: usize,
    stop_sync: Arc<AtomicBool>,
}

impl Drop for FrameLog {
    fn drop(&mut self) {
        self.stop_sync.store(true, Ordering::SeqCst);
    }
}

/// The next free name for a rotated log: `FILE.1`, `FILE.2`, ... (never an existing file).
fn rotated_name(path: &Path) -> PathBuf {
    let mut k = 1u64;
    loop {
        let mut name = path.as_os_str().to_owned();
        name.push(format!(".{k}"));
        let candidate = PathBuf::from(name);
        if !candidate.exists() {
            return candidate;
        }
        k += 1;
    }
}

impl LogState {
    /// Write the row in `buf`: rotate first at the cap; a failed write is cut back.
    fn write_row(&mut self) {
        let n = self.buf.len() as u64;
        // (Only a file with rows beyond its first ones: a cap below the header must not
        // rotate at every row.)
        if self.path.is_some()
            && self.len + n > self.max_bytes
            && self.len > self.preamble.len() as u64
        {
            self.rotate();
        }
        match self.sink.write_all(self.buf.as_bytes()) {
            Ok(()) => {
                self.len += n;
                self.health.rows += 1;
                if self.losing > 0 {
                    let lost = std::mem::take(&mut self.losing);
                    let row = event_row(
                        self.columns_of_preamble(),
                        0,
                        "log-lost",
                        &format!(
                            "{lost} rows could not be written (last error: {}); the log goes on",
                            self.health.last_error.as_deref().unwrap_or("?")
                        ),
                    );
                    if self.sink.write_all(row.as_bytes()).is_ok() {
                        self.len += row.len() as u64;
                        self.health.rows += 1;
                    } else {
                        let _ = self.sink.truncate(self.len);
                        self.losing = lost;
                    }
                }
            }
            Err(e) => {
                // Nothing torn stays: the next row starts where the last whole one ended.
                let _ = self.sink.truncate(self.len);
                if self.losing == 0 {
                    eprintln!(
                        "tordyn serve: the log{} cannot be written ({e}): rows are lost from \
                         now on and counted; the log says how many once it can write again",
                        self.path
                            .as_ref()
                            .map_or(String::new(), |p| format!(" {}", p.display()))
                    );
                }
                self.losing += 1;
                self.health.lost_rows += 1;
                self.health.last_error = Some(e.to_string());
            }
        }
    }

    fn columns_of_preamble(&self) -> usize {
        self.preamble
            .lines()
            .next()
            .map_or(HEAD.len() + 1, |h| h.split(',').count())
    }

    /// Close the file at its cap, rename it to the next free `FILE.N`, begin a new one.
    fn rotate(&mut self) {
        let Some(path) = self.path.clone() else {
            return;
        };
        let target = rotated_name(&path);
        let fresh = std::fs::rename(&path, &target).and_then(|_| File::create(&path));
        match fresh {
            Ok(mut file) => {
                let ok = std::io::Write::write_all(&mut file, self.preamble.as_bytes()).is_ok();
                self.len = if ok { self.preamble.len() as u64 } else { 0 };
                if let Ok(mut s) = self.syncing.lock() {
                    *s = file.try_clone().ok();
                }
                self.sink = Box::new(file);
                self.health.rotations += 1;
            }
            Err(e) => {
                // Go on in the full file rather than lose rows: said once, counted.
                self.health.last_error = Some(format!("rotation failed: {e}"));
                self.max_bytes = u64::MAX;
                eprintln!(
                    "tordyn serve: the log {} could not be rotated ({e}); it grows on",
                    path.display()
                );
            }
        }
    }
}

/// An event row for a log of `columns` columns.
fn event_row(columns: usize, connection: u64, event: &str, detail: &str) -> String {
    let mut buf = String::new();
    let _ = write!(buf, "{:.6},{connection},{event},,,,,", wall_s());
    for _ in HEAD.len()..columns - 1 {
        buf.push(',');
    }
    let _ = writeln!(
        buf,
        "\"{}\"",
        detail.replace('"', "\"\"").replace(['\n', '\r'], " ")
    );
    buf
}

/// An exchange as the log writes it.
pub struct ExchangeRow<'a> {
    pub connection: u64,
    pub seq: u64,
    pub time_s: f64,
    pub status: Status,
    /// From the measurement's last byte read to the answer's write, ns.
    pub service_ns: u64,
    pub values: &'a [f64],
    pub valid: &'a [bool],
    pub coil_a: &'a [f64],
    pub setpoints_a: &'a [f64],
    pub diagnostics: &'a [f64],
}

fn wall_s() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// The fixed columns before the signals, and the last one.
const HEAD: [&str; 7] = [
    "wall_time_s",
    "connection",
    "event",
    "seq",
    "time_s",
    "status",
    "service_us",
];

impl FrameLog {
    /// Create (truncate) `file` and write the header for the server's `accept`, rotated at
    /// [`DEFAULT_MAX_LOG_BYTES`].
    pub fn create(path: &Path, accept: &Accept) -> std::io::Result<Self> {
        Self::create_capped(path, accept, DEFAULT_MAX_LOG_BYTES)
    }

    /// [`Self::create`] rotated at `max_bytes`.
    pub fn create_capped(path: &Path, accept: &Accept, max_bytes: u64) -> std::io::Result<Self> {
        let file = File::create(path)?;
        let syncing = Arc::new(Mutex::new(file.try_clone().ok()));
        let log = Self::build(
            Box::new(file),
            accept,
            Some(path.to_path_buf()),
            max_bytes,
            syncing.clone(),
        )?;
        let stop = log.stop_sync.clone();
        // fdatasync off the connection's thread, once a second (module doc).
        let _ = std::thread::Builder::new()
            .name("tordyn-log-sync".into())
            .spawn(move || {
                while !stop.load(Ordering::SeqCst) {
                    for _ in 0..20 {
                        std::thread::sleep(Duration::from_millis(50));
                        if stop.load(Ordering::SeqCst) {
                            return;
                        }
                    }
                    let file = syncing
                        .lock()
                        .ok()
                        .and_then(|f| f.as_ref().and_then(|f| f.try_clone().ok()));
                    if let Some(f) = file {
                        let _ = f.sync_data();
                    }
                }
            });
        Ok(log)
    }

    /// A log into `sink` (no file: no rotation, no sync), for tests of a failing disk.
    pub fn with_sink(sink: Box<dyn LogSink>, accept: &Accept) -> std::io::Result<Self> {
        Self::build(sink, accept, None, u64::MAX, Arc::new(Mutex::new(None)))
    }

    fn build(
        mut sink: Box<dyn LogSink>,
        accept: &Accept,
        path: Option<PathBuf>,
        max_bytes: u64,
        syncing: Arc<Mutex<Option<File>>>,
    ) -> std::io::Result<Self> {
        let mut header: Vec<String> = HEAD.iter().map(|s| s.to_string()).collect();
        header.extend(
            accept
                .sensors
                .iter()
                .map(|s| format!("measured.{}", s.name)),
        );
        header.extend(accept.sensors.iter().map(|s| format!("valid.{}", s.name)));
        header.extend(accept.dampers.iter().map(|d| format!("coil_a.{d}")));
        header.extend(accept.dampers.iter().map(|d| format!("setpoint_a.{d}")));
        header.extend(accept.diagnostics.iter().map(|d| format!("diagnostic.{d}")));
        header.push("detail".into());
        let header: Vec<String> = header.iter().map(|h| column_name(h)).collect();
        let columns = header.len();
        let mut preamble = format!("{}\n", header.join(","));
        preamble.push_str(&event_row(
            columns,
            0,
            "start",
            &format!(
                "strategy={} sampling_period_s={:e} version={}",
                accept.strategy, accept.sampling_period_s, accept.version
            ),
        ));
        // Before the first frame, in one whole row like every other: a log cut anywhere
        // after its first rows still says what its numbers measure.
        let units: serde_json::Map<String, serde_json::Value> = column_units(accept)
            .into_iter()
            .filter_map(|(c, u)| Some((c, serde_json::Value::String(u?))))
            .collect();
        preamble.push_str(&event_row(
            columns,
            0,
            "units",
            &serde_json::Value::Object(units).to_string(),
        ));
        sink.write_all(preamble.as_bytes())?;
        Ok(FrameLog {
            state: Mutex::new(LogState {
                sink,
                buf: String::with_capacity(1 << 16),
                len: preamble.len() as u64,
                losing: 0,
                health: LogHealth {
                    rows: 3,
                    ..LogHealth::default()
                },
                path,
                preamble,
                max_bytes,
                syncing,
            }),
            columns,
            stop_sync: Arc::new(AtomicBool::new(false)),
        })
    }

    /// What the log has written, lost and rotated so far.
    pub fn health(&self) -> LogHealth {
        self.state
            .lock()
            .map_or_else(|_| LogHealth::default(), |s| s.health.clone())
    }

    /// Write one exchange (no allocation once the buffer has grown to a row).
    pub fn exchange(&self, x: &ExchangeRow<'_>) {
        let Ok(mut guard) = self.state.lock() else {
            return;
        };
        let state = &mut *guard;
        let buf = &mut state.buf;
        buf.clear();
        let _ = write!(
            buf,
            "{:.6},{},exchange,{},{:e},{},{:.3}",
            wall_s(),
            x.connection,
            x.seq,
            x.time_s,
            x.status.name(),
            x.service_ns as f64 / 1000.0
        );
        for v in x.values {
            let _ = write!(buf, ",{v:e}");
        }
        for v in x.valid {
            buf.push_str(if *v { ",1" } else { ",0" });
        }
        for v in x.coil_a.iter().chain(x.setpoints_a).chain(x.diagnostics) {
            let _ = write!(buf, ",{v:e}");
        }
        buf.push_str(",\n");
        state.write_row();
    }

    /// Sync the file now (a stopping server's last rows; otherwise the sync thread does it
    /// once a second).
    pub fn sync(&self) {
        let Ok(state) = self.state.lock() else {
            return;
        };
        let syncing = state.syncing.clone();
        drop(state);
        let file = syncing
            .lock()
            .ok()
            .and_then(|s| s.as_ref().and_then(|f| f.try_clone().ok()));
        if let Some(f) = file {
            let _ = f.sync_data();
        }
    }

    /// Write an event row (`detail`: free text, quoted).
    pub fn event(&self, connection: u64, event: &str, detail: &str) {
        let Ok(mut guard) = self.state.lock() else {
            return;
        };
        let state = &mut *guard;
        let buf = &mut state.buf;
        buf.clear();
        let _ = write!(buf, "{:.6},{connection},{event},,,,,", wall_s());
        for _ in HEAD.len()..self.columns - 1 {
            buf.push(',');
        }
        let _ = writeln!(
            buf,
            "\"{}\"",
            detail.replace('"', "\"\"").replace(['\n', '\r'], " ")
        );
        state.write_row();
    }
}

/// A column name as the header writes it: a name with a comma (a diagnostic's "slip, rad/s")
/// would split its column.
fn column_name(name: &str) -> String {
    name.replace([',', '\n', '\r', '"'], ";")
}

/// The unit of a strategy's diagnostic from its name: the text after its last ", " (`slip,
/// rad/s`), `Hz` for a name ending in `_hz`; None for a name that gives none (a flag).
pub fn diagnostic_unit(name: &str) -> Option<String> {
    if let Some((_, unit)) = name.rsplit_once(", ") {
        return Some(unit.to_string());
    }
    name.ends_with("_hz").then(|| "Hz".to_string())
}

/// Every column of the log for `accept` with its unit (docs/protocol.md "The log"), None
/// for columns without one (counts, names, flags, text).
pub fn column_units(accept: &Accept) -> Vec<(String, Option<String>)> {
    let unit = |u: &str| Some(u.to_string());
    let mut c: Vec<(String, Option<String>)> = vec![
        ("wall_time_s".into(), unit("s")),
        ("time_s".into(), unit("s")),
        ("service_us".into(), unit("us")),
    ];
    for s in &accept.sensors {
        c.push((column_name(&format!("measured.{}", s.name)), unit(&s.unit)));
    }
    for d in &accept.dampers {
        c.push((column_name(&format!("coil_a.{d}")), unit("A")));
        c.push((column_name(&format!("setpoint_a.{d}")), unit("A")));
    }
    for g in &accept.diagnostics {
        c.push((column_name(&format!("diagnostic.{g}")), diagnostic_unit(g)));
    }
    c
}

/// An exchange read back from a log.
#[derive(Debug, Clone, PartialEq)]
pub struct LoggedExchange {
    pub wall_time_s: f64,
    pub connection: u64,
    pub seq: u64,
    pub time_s: f64,
    pub status: String,
    pub service_us: f64,
    pub values: Vec<f64>,
    pub valid: Vec<bool>,
    pub coil_a: Vec<f64>,
    pub setpoints_a: Vec<f64>,
    pub diagnostics: Vec<f64>,
}

/// An event read back from a log.
#[derive(Debug, Clone, PartialEq)]
pub struct LoggedEvent {
    pub wall_time_s: f64,
    pub connection: u64,
    pub event: String,
    pub detail: String,
}

/// A log read back.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LogContents {
    pub sensors: Vec<String>,
    pub dampers: Vec<String>,
    pub diagnostics: Vec<String>,
    pub exchanges: Vec<LoggedExchange>,
    pub events: Vec<LoggedEvent>,
    /// Unit of each column that has one, from the log's `units` event (empty for a log
    /// written before units were recorded).
    pub units: std::collections::BTreeMap<String, String>,
    /// Bytes after the last whole row (a row torn by a kill), left out.
    pub torn_tail_bytes: usize,
    /// Whole rows that could not be read (a log glued by an old server on a full disk, an
    /// edited file), left out: how many, and the first ones' line numbers and reasons.
    pub skipped_rows: usize,
    pub skipped: Vec<(usize, String)>,
}

impl LogContents {
    /// The unit of a column (`measured.torque-meter-I`, `coil_a.MR-damper-1`, ...), if the
    /// log records one.
    pub fn unit(&self, column: &str) -> Option<&str> {
        self.units.get(column).map(String::as_str)
    }
}

/// Read a log: every whole row; a torn last row (no newline) is left out and counted in
/// [`LogContents::torn_tail_bytes`]; a malformed whole row is left out and reported in
/// [`LogContents::skipped`] with its line (one bad row does not lose the file). A header that
/// is not a frame log's is an error.
pub fn read_log(bytes: &[u8]) -> Result<LogContents, String> {
    let end = bytes.iter().rposition(|b| *b == b'\n').map_or(0, |k| k + 1);
    let text =
        std::str::from_utf8(&bytes[..end]).map_err(|e| format!("the log is not UTF-8: {e}"))?;
    let mut lines = text.lines();
    let header = lines.next().ok_or("the log has no header row")?;
    let cols: Vec<&str> = header.split(',').collect();
    if cols.len() < HEAD.len() + 1 || cols[..HEAD.len()] != HEAD || cols.last() != Some(&"detail") {
        return Err(format!("line 1 is not a tordyn frame log header: {header}"));
    }
    let mut c = LogContents {
        torn_tail_bytes: bytes.len() - end,
        ..LogContents::default()
    };
    let named = |prefix: &str| -> Vec<String> {
        cols.iter()
            .filter_map(|k| k.strip_prefix(prefix).map(str::to_string))
            .collect()
    };
    c.sensors = named("measured.");
    c.dampers = named("coil_a.");
    c.diagnostics = named("diagnostic.");
    let (ns, nd, ng) = (c.sensors.len(), c.dampers.len(), c.diagnostics.len());
    if cols.len() != HEAD.len() + 2 * ns + 2 * nd + ng + 1 {
        return Err("line 1: the header's signal columns do not pair up".into());
    }
    for (k, line) in lines.enumerate() {
        let at = k + 2;
        match parse_row(line, &cols, (ns, nd)) {
            Ok(Row::Exchange(x)) => c.exchanges.push(x),
            Ok(Row::Event(e, units)) => {
                c.units.extend(units);
                c.events.push(e);
            }
            Err(what) => {
                c.skipped_rows += 1;
                if c.skipped.len() < MAX_SKIPPED_KEPT {
                    c.skipped.push((at, what));
                }
            }
        }
    }
    Ok(c)
}

/// Skipped rows whose line and reason a log keeps ([`LogContents::skipped`]).
const MAX_SKIPPED_KEPT: usize = 20;

enum Row {
    Exchange(LoggedExchange),
    Event(LoggedEvent, std::collections::BTreeMap<String, String>),
}

/// One whole row of a log with the header `cols` and `(ns, nd)` sensors and dampers.
fn parse_row(line: &str, cols: &[&str], (ns, nd): (usize, usize)) -> Result<Row, String> {
    let fields: Vec<&str> = line.splitn(cols.len(), ',').collect();
    if fields.len() != cols.len() {
        return Err(format!(
            "{} fields, the header has {}",
            fields.len(),
            cols.len()
        ));
    }
    let num = |s: &str| {
        s.parse::<f64>()
            .map_err(|_| format!("`{s}` is not a number"))
    };
    let int = |s: &str| {
        s.parse::<u64>()
            .map_err(|_| format!("`{s}` is not an integer"))
    };
    let wall_time_s = num(fields[0])?;
    let connection = int(fields[1])?;
    if fields[2] != "exchange" {
        let d = fields[cols.len() - 1];
        let detail = d
            .strip_prefix('"')
            .and_then(|d| d.strip_suffix('"'))
            .ok_or("an event's detail is not quoted")?
            .replace("\"\"", "\"");
        let mut units = std::collections::BTreeMap::new();
        if fields[2] == "units" {
            units = serde_json::from_str(&detail)
                .map_err(|e| format!("the units are not a JSON object: {e}"))?;
        }
        return Ok(Row::Event(
            LoggedEvent {
                wall_time_s,
                connection,
                event: fields[2].to_string(),
                detail,
            },
            units,
        ));
    }
    let signals = &fields[HEAD.len()..cols.len() - 1];
    let nums = |s: &[&str]| s.iter().map(|x| num(x)).collect::<Result<Vec<f64>, _>>();
    if let Some(v) = signals[ns..2 * ns]
        .iter()
        .find(|v| **v != "0" && **v != "1")
    {
        return Err(format!("a valid flag is `{v}` (allowed: 0, 1)"));
    }
    Ok(Row::Exchange(LoggedExchange {
        wall_time_s,
        connection,
        seq: int(fields[3])?,
        time_s: num(fields[4])?,
        status: fields[5].to_string(),
        service_us: num(fields[6])?,
        values: nums(&signals[..ns])?,
        valid: signals[ns..2 * ns].iter().map(|v| *v == "1").collect(),
        coil_a: nums(&signals[2 * ns..2 * ns + nd])?,
        setpoints_a: nums(&signals[2 * ns + nd..2 * ns + 2 * nd])?,
        diagnostics: nums(&signals[2 * ns + 2 * nd..])?,
    }))
}
