//! `tordyn log FILE --out DIR`: summarize and plot a `tordyn serve --log` file (issue 14
//! item 2): log_summary.json (counts, statuses, gaps, events, the service time's
//! distribution), log_stats.csv (per signal: min, max, mean, RMS) and log.svg (the measured
//! signals, the coil currents and set-points, the service time).

use std::path::PathBuf;

use clap::Args;
use tordyn_rig::log::read_log;

use crate::output::plot::chart::{self, Axes, Series};
use crate::output::{self, OutputFile};
use crate::InputError;

#[derive(Args)]
pub struct LogArgs {
    /// The log (CSV) written by `tordyn serve --log`.
    pub file: PathBuf,
    /// Print log_summary.json's contents to standard output instead of the summary line.
    #[arg(long)]
    pub json: bool,
    /// Output directory for log_summary.json, log_stats.csv and log.svg (optional with
    /// --json).
    #[arg(long, value_name = "DIR", required_unless_present = "json")]
    pub out: Option<PathBuf>,
}

/// Min, max, mean and RMS of a signal's finite values.
type Stats = (f64, f64, f64, f64);

fn stats(v: &[f64]) -> Stats {
    let finite: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    let n = finite.len().max(1) as f64;
    let min = finite.iter().copied().fold(f64::INFINITY, f64::min);
    let max = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mean = finite.iter().sum::<f64>() / n;
    let rms = (finite.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
    (min, max, mean, rms)
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1]
}

pub fn run(args: &LogArgs) -> anyhow::Result<()> {
    let bytes = std::fs::read(&args.file)
        .map_err(|e| InputError(format!("cannot read log {}: {e}", args.file.display())))?;
    let log = read_log(&bytes).map_err(|e| InputError(format!("{}: {e}", args.file.display())))?;
    if log.torn_tail_bytes > 0 {
        eprintln!(
            "note: {} ends in a torn row of {} bytes (the server was killed while writing it): left out",
            args.file.display(),
            log.torn_tail_bytes
        );
    }
    if log.skipped_rows > 0 {
        let first: Vec<String> = log
            .skipped
            .iter()
            .take(3)
            .map(|(line, why)| format!("line {line}: {why}"))
            .collect();
        eprintln!(
            "note: {} has {} malformed row(s), left out ({}{})",
            args.file.display(),
            log.skipped_rows,
            first.join("; "),
            if log.skipped_rows > 3 { "; ..." } else { "" }
        );
    }
    let x = &log.exchanges;
    // Gaps: a sequence number that does not follow its predecessor on the same connection.
    let gaps = x
        .windows(2)
        .filter(|w| w[0].connection == w[1].connection && w[1].seq != w[0].seq + 1)
        .count();
    let mut service: Vec<f64> = x.iter().map(|e| e.service_us).collect();
    service.sort_by(f64::total_cmp);
    let mut statuses = std::collections::BTreeMap::new();
    for e in x {
        *statuses.entry(e.status.clone()).or_insert(0usize) += 1;
    }
    let mut events = std::collections::BTreeMap::new();
    for e in &log.events {
        *events.entry(e.event.clone()).or_insert(0usize) += 1;
    }
    // Per signal statistics.
    let mut rows: Vec<(String, &str, Stats)> = Vec::new();
    // A log from before units were recorded says so instead of guessing.
    let sensor_unit = |name: &str| log.unit(&format!("measured.{name}"));
    for (k, name) in log.sensors.iter().enumerate() {
        let v: Vec<f64> = x.iter().map(|e| e.values[k]).collect();
        let unit = sensor_unit(name).unwrap_or("sensor unit");
        rows.push((format!("measured.{name}"), unit, stats(&v)));
    }
    for (k, d) in log.dampers.iter().enumerate() {
        let c: Vec<f64> = x.iter().map(|e| e.coil_a[k]).collect();
        let s: Vec<f64> = x.iter().map(|e| e.setpoints_a[k]).collect();
        rows.push((format!("coil_a.{d}"), "A", stats(&c)));
        rows.push((format!("setpoint_a.{d}"), "A", stats(&s)));
    }
    rows.push(("service_us".into(), "us", stats(&service)));
    let csv = output::csv_string(|w| {
        w.write_record(["signal", "unit", "min", "max", "mean", "rms"])?;
        let mut f = output::Fields::default();
        for (name, unit, (a, b, c, d)) in &rows {
            w.write_field(name)?;
            w.write_field(unit)?;
            for v in [*a, *b, *c, *d] {
                f.optional(w, v.is_finite().then_some(v))?;
            }
            f.end(w)?;
        }
        Ok(())
    })?;
    let summary = serde_json::json!({
        "log": args.file.display().to_string(),
        "exchanges": x.len(),
        "connections": x.iter().map(|e| e.connection).collect::<std::collections::BTreeSet<_>>().len(),
        "first_seq": x.first().map(|e| e.seq), "last_seq": x.last().map(|e| e.seq),
        "sequence_gaps": gaps,
        "time_span_s": x.first().zip(x.last()).map(|(a, b)| [a.time_s, b.time_s]),
        "statuses": statuses, "events": events,
        "torn_tail_bytes": log.torn_tail_bytes,
        "skipped_rows": log.skipped_rows,
        "skipped": log.skipped.iter().map(|(line, why)| serde_json::json!({"line": line, "reason": why})).collect::<Vec<_>>(),
        "service_us": { "p50": quantile(&service, 0.5), "p99": quantile(&service, 0.99), "max": service.last() },
        "sensors": log.sensors, "dampers": log.dampers, "diagnostics": log.diagnostics,
        "units": log.units,
    });
    // One series per connection: each run starts again at rig time 0, and one line through
    // all of them would retrace to t = 0 at every reconnection. The most exchanged
    // connections are drawn, at most MAX_DRAWN_CONNECTIONS (the summary counts them all).
    const MAX_DRAWN_CONNECTIONS: usize = 6;
    let mut per_connection: Vec<(u64, usize)> = Vec::new();
    for e in x {
        match per_connection.iter_mut().find(|(c, _)| *c == e.connection) {
            Some((_, n)) => *n += 1,
            None => per_connection.push((e.connection, 1)),
        }
    }
    let all_connections = per_connection.len();
    per_connection.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    per_connection.truncate(MAX_DRAWN_CONNECTIONS);
    per_connection.sort();
    let drawn: Vec<u64> = per_connection.iter().map(|c| c.0).collect();
    let line_of = |label: String, y: &dyn Fn(&tordyn_rig::log::LoggedExchange) -> f64| {
        drawn
            .iter()
            .map(|&c| {
                let points: Vec<(f64, f64)> = x
                    .iter()
                    .filter(|e| e.connection == c)
                    .map(|e| (e.time_s, y(e)))
                    .filter(|p| p.1.is_finite())
                    .collect();
                let label = if drawn.len() > 1 {
                    format!("{label} (connection {c})")
                } else {
                    label.clone()
                };
                Series::line(label, points)
            })
            .collect::<Vec<Series>>()
    };
    // One panel of measured signals per unit (torques and speeds differ by orders of
    // magnitude and cannot share an axis), in the order the units first appear.
    let mut by_unit: Vec<(Option<&str>, Vec<Series>)> = Vec::new();
    for (k, n) in log.sensors.iter().enumerate() {
        let unit = sensor_unit(n);
        let label = unit.map_or_else(|| n.clone(), |u| format!("{n} [{u}]"));
        let s = line_of(label, &|e| e.values[k]);
        match by_unit.iter_mut().find(|(u, _)| *u == unit) {
            Some((_, v)) => v.extend(s),
            None => by_unit.push((unit, s)),
        }
    }
    let mut currents = Vec::new();
    for (k, d) in log.dampers.iter().enumerate() {
        currents.extend(line_of(format!("{d} set-point"), &|e| e.setpoints_a[k]));
        for mut c in line_of(format!("{d} coil current"), &|e| e.coil_a[k]) {
            c.dashed = true;
            currents.push(c);
        }
    }
    let latency = line_of("server service time".into(), &|e| e.service_us);
    let mut panels: Vec<(Axes, Vec<Series>)> = by_unit
        .into_iter()
        .map(|(unit, signals)| {
            let y = match unit {
                Some(u) => format!("{} [{u}]", quantity(u)),
                None => "Measured value (no units in the log)".to_string(),
            };
            let title = if all_connections > drawn.len() {
                format!(
                    "{}: measured signals ({} of {all_connections} connections, the longest)",
                    args.file.display(),
                    drawn.len()
                )
            } else {
                format!("{}: measured signals", args.file.display())
            };
            (Axes::new(title, "Rig time [s]", y), signals)
        })
        .collect();
    panels.extend([
        (
            Axes::new("Damper currents", "Rig time [s]", "Current [A]"),
            currents,
        ),
        (
            Axes::new(
                "Service time (measurement read to answer written)",
                "Rig time [s]",
                "Service time [us]",
            ),
            latency,
        ),
    ]);
    let height = 1100 + 350 * panels.len().saturating_sub(3) as u32;
    let json = serde_json::to_string_pretty(&summary)?;
    let files = [
        OutputFile::new("log_summary.json", json.clone()),
        OutputFile::new("log_stats.csv", csv),
        OutputFile::new("log.svg", chart::svg((1000, height), 1, &panels)?),
    ];
    if !output::deliver(
        args.out.as_deref(),
        &files,
        args.json.then_some(json.as_str()),
    )? {
        return Ok(());
    }
    println!(
        "{} exchanges on {} connection(s), {} sequence gaps, statuses {}; service p50 {:.1} us, p99 {:.1} us",
        x.len(),
        summary["connections"],
        gaps,
        statuses
            .iter()
            .map(|(name, n)| format!("{name} {n}"))
            .collect::<Vec<_>>()
            .join(", "),
        quantile(&service, 0.5),
        quantile(&service, 0.99),
    );
    output::say_wrote(
        "log_summary.json, log_stats.csv, log.svg",
        args.out.as_deref(),
    );
    Ok(())
}

/// The quantity a sensor unit measures, for an axis label.
fn quantity(unit: &str) -> &'static str {
    match unit {
        "N m" => "Torque",
        "rad" => "Angle",
        "rad/s" => "Speed",
        _ => "Measured value",
    }
}
