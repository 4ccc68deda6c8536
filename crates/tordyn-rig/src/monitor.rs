//! The live state of a server for its monitoring page (issue 14 item 5): the last exchanges
//! (decimated to [`Snapshot::RATE_HZ`], a fixed ring of [`Snapshot::CAPACITY`]), the status
//! and the counts, as JSON. Recording an exchange allocates nothing.

use std::sync::Arc;

use super::frames::{Accept, Exchange};
use super::protocol::Status;
use super::server::Shared;

/// The recent exchanges of a server.
pub struct Snapshot {
    accept: Accept,
    /// Exchanges answered since the start.
    pub exchanges: u64,
    /// Exchanges answered with a safe current.
    pub safe_exchanges: u64,
    /// The last status (also set by a silence).
    pub status: Status,
    /// The safe current per damper, A, and where it comes from (`configured`,
    /// `open-loop-optimum`).
    pub safe_current_a: Vec<f64>,
    pub safe_current_source: String,
    last_seq: u64,
    last_service_ns: u32,
    last_kept_s: f64,
    head: usize,
    len: usize,
    time_s: Vec<f64>,
    values: Vec<f64>,
    coil_a: Vec<f64>,
    setpoints_a: Vec<f64>,
}

impl Snapshot {
    /// Exchanges kept.
    pub const CAPACITY: usize = 2000;
    /// At most this many kept per second of rig time, Hz.
    pub const RATE_HZ: f64 = 500.0;

    /// An empty snapshot for a server that answers hellos with `accept`.
    pub fn new(accept: &Accept) -> Self {
        let (ns, nd) = (accept.sensors.len(), accept.dampers.len());
        Snapshot {
            accept: accept.clone(),
            exchanges: 0,
            safe_exchanges: 0,
            status: Status::Ok,
            safe_current_a: vec![0.0; nd],
            safe_current_source: "configured".into(),
            last_seq: 0,
            last_service_ns: 0,
            last_kept_s: f64::NEG_INFINITY,
            head: 0,
            len: 0,
            time_s: vec![0.0; Self::CAPACITY],
            values: vec![0.0; Self::CAPACITY * ns],
            coil_a: vec![0.0; Self::CAPACITY * nd],
            setpoints_a: vec![0.0; Self::CAPACITY * nd],
        }
    }

    /// Count an exchange and keep it if it is due.
    pub fn record(&mut self, x: &Exchange<'_>) {
        self.exchanges += 1;
        self.safe_exchanges += (x.status != Status::Ok) as u64;
        self.status = x.status;
        self.last_seq = x.seq;
        self.last_service_ns = x.service_ns;
        // A new run starts at an earlier time: keep from there.
        if x.time_s < self.last_kept_s {
            self.len = 0;
            self.last_kept_s = f64::NEG_INFINITY;
        }
        // (Sample times are sums of steps: a relative slack keeps every other one at 1 kHz.)
        if x.time_s - self.last_kept_s < (1.0 - 1e-6) / Self::RATE_HZ {
            return;
        }
        self.last_kept_s = x.time_s;
        let (ns, nd) = (self.accept.sensors.len(), self.accept.dampers.len());
        let slot = (self.head + self.len) % Self::CAPACITY;
        if self.len == Self::CAPACITY {
            self.head = (self.head + 1) % Self::CAPACITY;
        } else {
            self.len += 1;
        }
        self.time_s[slot] = x.time_s;
        if x.values.len() == ns && x.coil_a.len() == nd && x.setpoints_a.len() == nd {
            self.values[slot * ns..(slot + 1) * ns].copy_from_slice(x.values);
            self.coil_a[slot * nd..(slot + 1) * nd].copy_from_slice(x.coil_a);
            self.setpoints_a[slot * nd..(slot + 1) * nd].copy_from_slice(x.setpoints_a);
        }
    }

    /// The state as JSON: names and units, counts, status, and per signal the kept samples in
    /// time order (non-finite values as null).
    pub fn to_json(&self) -> serde_json::Value {
        let (ns, nd) = (self.accept.sensors.len(), self.accept.dampers.len());
        let slots: Vec<usize> = (0..self.len)
            .map(|k| (self.head + k) % Self::CAPACITY)
            .collect();
        let series = |data: &[f64], n: usize, j: usize| -> Vec<Option<f64>> {
            slots
                .iter()
                .map(|s| Some(data[s * n + j]).filter(|v| v.is_finite()))
                .collect()
        };
        serde_json::json!({
            "strategy": self.accept.strategy,
            "sampling_period_s": self.accept.sampling_period_s,
            "sensors": self.accept.sensors.iter().map(|s| serde_json::json!({"name": s.name, "unit": s.unit})).collect::<Vec<_>>(),
            "dampers": self.accept.dampers,
            "exchanges": self.exchanges,
            "safe_exchanges": self.safe_exchanges,
            "status": self.status.name(),
            "safe_current_a": self.safe_current_a,
            "safe_current_source": self.safe_current_source,
            "last_seq": self.last_seq,
            "last_service_us": self.last_service_ns as f64 / 1000.0,
            "time_s": slots.iter().map(|s| self.time_s[*s]).collect::<Vec<_>>(),
            "measured": (0..ns).map(|j| series(&self.values, ns, j)).collect::<Vec<_>>(),
            "coil_a": (0..nd).map(|j| series(&self.coil_a, nd, j)).collect::<Vec<_>>(),
            "setpoint_a": (0..nd).map(|j| series(&self.setpoints_a, nd, j)).collect::<Vec<_>>(),
        })
    }
}

/// A handle on a server's live state (for the monitoring page's thread).
#[derive(Clone)]
pub struct Live(pub(crate) Arc<Shared>);

impl Live {
    /// Write an event row to the server's log (connection 0, the server's own) and sync the
    /// file: the last row of a server that is being stopped (`stop`, with the signal).
    pub fn log_event(&self, event: &str, detail: &str) {
        if let Some(l) = &self.0.log {
            l.event(0, event, detail);
            l.sync();
        }
    }

    /// The state as JSON text, with the log's health (`log`: rows written and lost, the last
    /// write error, rotations; null without a log).
    pub fn json(&self) -> String {
        let log = self.0.log.as_ref().map(|l| l.health());
        self.0.snapshot.lock().map_or_else(
            |_| "{}".to_string(),
            |s| {
                let mut v = s.to_json();
                v["log"] = serde_json::to_value(log).unwrap_or(serde_json::Value::Null);
                v.to_string()
            },
        )
    }
}
