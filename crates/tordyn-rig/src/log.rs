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

use std::fmt::Write as _;
use std::fs::File;
use std::io::Write as _;
use std::sync::Mutex;
use std::time::{SystemTime, UNIX_EPOCH};

use super::frames::Accept;
use super::protocol::Status;

/// The log file of a server, shared by its connections.
pub struct FrameLog {
    file: Mutex<(File, String)>,
    columns: usize,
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
    /// Create (truncate) `file` and write the header for the server's `accept`.
    pub fn create(path: &std::path::Path, accept: &Accept) -> std::io::Result<Self> {
        let mut file = File::create(path)?;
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
        file.write_all(format!("{}\n", header.join(",")).as_bytes())?;
        let log = FrameLog {
            file: Mutex::new((file, String::with_capacity(1 << 16))),
            columns,
        };
        log.event(
            0,
            "start",
            &format!(
                "strategy={} sampling_period_s={:e} version={}",
                accept.strategy, accept.sampling_period_s, accept.version
            ),
        );
        // Before the first frame, in one whole row like every other: a log cut anywhere
        // after its first rows still says what its numbers measure.
        let units: serde_json::Map<String, serde_json::Value> = column_units(accept)
            .into_iter()
            .filter_map(|(c, u)| Some((c, serde_json::Value::String(u?))))
            .collect();
        log.event(0, "units", &serde_json::Value::Object(units).to_string());
        Ok(log)
    }

    /// Write one exchange (no allocation once the buffer has grown to a row).
    pub fn exchange(&self, x: &ExchangeRow<'_>) {
        let Ok(mut guard) = self.file.lock() else {
            return;
        };
        let (file, buf) = &mut *guard;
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
        // A failing disk must not stop the controller; the rows lost show as a gap in `seq`.
        let _ = file.write_all(buf.as_bytes());
    }

    /// Write an event row (`detail`: free text, quoted).
    pub fn event(&self, connection: u64, event: &str, detail: &str) {
        let Ok(mut guard) = self.file.lock() else {
            return;
        };
        let (file, buf) = &mut *guard;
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
        let _ = file.write_all(buf.as_bytes());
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
}

impl LogContents {
    /// The unit of a column (`measured.torque-meter-I`, `coil_a.MR-damper-1`, ...), if the
    /// log records one.
    pub fn unit(&self, column: &str) -> Option<&str> {
        self.units.get(column).map(String::as_str)
    }
}

/// Read a log: every whole row; a torn last row (no newline) is left out and counted in
/// [`LogContents::torn_tail_bytes`]. A malformed whole row is an error naming its line.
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
        let bad = |what: &str| format!("line {at}: {what}");
        let fields: Vec<&str> = line.splitn(cols.len(), ',').collect();
        if fields.len() != cols.len() {
            return Err(bad(&format!(
                "{} fields, the header has {}",
                fields.len(),
                cols.len()
            )));
        }
        let num = |s: &str| {
            s.parse::<f64>()
                .map_err(|_| bad(&format!("`{s}` is not a number")))
        };
        let int = |s: &str| {
            s.parse::<u64>()
                .map_err(|_| bad(&format!("`{s}` is not an integer")))
        };
        let wall_time_s = num(fields[0])?;
        let connection = int(fields[1])?;
        if fields[2] != "exchange" {
            let d = fields[cols.len() - 1];
            let detail = d
                .strip_prefix('"')
                .and_then(|d| d.strip_suffix('"'))
                .ok_or_else(|| bad("an event's detail is not quoted"))?
                .replace("\"\"", "\"");
            if fields[2] == "units" {
                let map: std::collections::BTreeMap<String, String> = serde_json::from_str(&detail)
                    .map_err(|e| bad(&format!("the units are not a JSON object: {e}")))?;
                c.units.extend(map);
            }
            c.events.push(LoggedEvent {
                wall_time_s,
                connection,
                event: fields[2].to_string(),
                detail,
            });
            continue;
        }
        let signals = &fields[HEAD.len()..cols.len() - 1];
        let nums = |s: &[&str]| s.iter().map(|x| num(x)).collect::<Result<Vec<f64>, _>>();
        c.exchanges.push(LoggedExchange {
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
        });
    }
    Ok(c)
}
