//! The study report's closed-loop section (issue 13 item 6): the comparison of the control
//! file's strategies across its scenarios, and a plain verdict, with the numbers, on the claim
//! the paper cites (Szolc et al. 2010): under a load with one dominant frequency, open loop is
//! about as effective as closed loop.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use crate::commands::report::escape;

/// Relative difference under which open and closed loop count as "about as effective" on the
/// steady resonant load: 10 % of the passive peak's reduction.
const ABOUT_AS_EFFECTIVE: f64 = 0.10;

/// Kinds that hold a current independent of the measurements once set: open loop (`scheduled`
/// is the open-loop optimum per frequency: after it locks it holds the map's current).
fn is_open_loop(kind: &str) -> bool {
    kind == "constant" || kind == "scheduled"
}

/// The section's HTML, or None when the study ran no closed loop (no control file).
pub fn section(
    out: &Path,
    svg: impl Fn(&Path) -> anyhow::Result<String>,
) -> anyhow::Result<Option<String>> {
    let path = out.join("control/control_runs.json");
    if !path.exists() {
        return Ok(None);
    }
    let runs = super::read_json(&path)?;
    let reference = runs["reference_sensor"]
        .as_str()
        .map(str::to_string)
        .or_else(|| {
            runs["runs"]
                .as_array()
                .and_then(|r| r.first())
                .and_then(|r| r["sensor"].as_str().map(str::to_string))
        })
        .unwrap_or_default();
    // scenario -> strategy -> (kind, peak relative to passive), at the nominal ring inertia.
    let mut table: BTreeMap<String, Vec<(String, String, f64)>> = BTreeMap::new();
    let mut order: Vec<String> = Vec::new();
    for r in runs["runs"].as_array().into_iter().flatten() {
        if r["sensor"].as_str() != Some(reference.as_str())
            || r["ring_inertia_factor"].as_f64() != Some(1.0)
        {
            continue;
        }
        let (Some(scenario), Some(strategy), Some(kind), Some(ratio)) = (
            r["scenario"].as_str(),
            r["strategy"].as_str(),
            r["kind"].as_str(),
            r["peak_vs_passive"].as_f64(),
        ) else {
            continue;
        };
        if !order.iter().any(|s| s == scenario) {
            order.push(scenario.to_string());
        }
        table.entry(scenario.to_string()).or_default().push((
            strategy.to_string(),
            kind.to_string(),
            ratio,
        ));
    }
    let Some(first) = order.first().and_then(|s| table.get(s)) else {
        return Ok(None);
    };
    let strategies: Vec<(String, String)> = first
        .iter()
        .map(|(s, k, _)| (s.clone(), k.clone()))
        .collect();
    let mut h = String::new();
    h += "<h2>Closed-loop semi-active control (the paper's next step)</h2>\n";
    writeln!(
        h,
        "<p>Every strategy of <code>{}</code> in every scenario, through the sampled-data loop (sensors sampled, set-points held, amplifier and coil lag; docs/closed-loop.md). The table gives the peak dynamic torque at <b>{}</b> relative to the passive 0 A train in the same scenario (lower is better; open-loop strategies marked *).</p>",
        escape(runs["control"].as_str().unwrap_or("the control file")),
        escape(&reference)
    )?;
    h += "<table><tr><th>scenario</th>";
    for (s, k) in &strategies {
        let mark = if is_open_loop(k) { "*" } else { "" };
        write!(h, "<th>{}{mark}</th>", escape(s))?;
    }
    h += "</tr>\n";
    for scenario in &order {
        write!(h, "<tr><td>{}</td>", escape(scenario))?;
        for (s, _) in &strategies {
            let v = table[scenario].iter().find(|x| &x.0 == s).map(|x| x.2);
            match v {
                Some(v) => write!(h, "<td>{v:.3}</td>")?,
                None => h += "<td>-</td>",
            }
        }
        h += "</tr>\n";
    }
    h += "</table>\n";
    h += &verdict(&order, &table);
    let figure = out.join("control/comparison.svg");
    if figure.exists() {
        h += &svg(&figure)?;
    }
    Ok(Some(h))
}

/// A strategy's name and its peak relative to the passive run.
type Named<'a> = Option<(&'a str, f64)>;

/// The best (lowest) ratio of the open-loop and of the feedback strategies in a scenario, with
/// their names; passive runs (ratio 1 by definition at 0 A) count as open loop.
fn best(rows: &[(String, String, f64)]) -> (Named<'_>, Named<'_>) {
    let pick = |open: bool| {
        rows.iter()
            .filter(|r| is_open_loop(&r.1) == open)
            .min_by(|a, b| a.2.total_cmp(&b.2))
            .map(|r| (r.0.as_str(), r.2))
    };
    (pick(true), pick(false))
}

fn verdict(order: &[String], table: &BTreeMap<String, Vec<(String, String, f64)>>) -> String {
    let mut h = String::from("<p>");
    if let Some(rows) = table.get("resonant") {
        if let (Some((o, ro)), Some((c, rc))) = best(rows) {
            // Compared on the reductions (1 - ratio): how much of the passive peak each removes.
            let (cut_open, cut_closed) = (1.0 - ro, 1.0 - rc);
            let holds = (cut_closed - cut_open).abs() <= ABOUT_AS_EFFECTIVE;
            let _ = write!(
                h,
                "<b>The claim (Szolc et al. 2010: with one dominant frequency, open loop is about as effective as closed loop) {} on this model.</b> On the steady resonant load the best open-loop strategy, <code>{}</code>, leaves {:.2} of the passive peak, the best feedback strategy, <code>{}</code>, {:.2}: they remove {:.0} % and {:.0} % of it (\"about as effective\": within {:.0} points). ",
                if holds { "holds" } else { "does not hold" },
                escape(o), ro, escape(c), rc, 100.0 * cut_open, 100.0 * cut_closed, 100.0 * ABOUT_AS_EFFECTIVE
            );
        }
    }
    let mut wins = Vec::new();
    let mut losses = Vec::new();
    for scenario in order.iter().filter(|s| s.as_str() != "resonant") {
        if let (Some((o, ro)), Some((c, rc))) = best(&table[scenario]) {
            let line = format!(
                "{} ({} {:.2} against {} {:.2})",
                escape(scenario),
                escape(c),
                rc,
                escape(o),
                ro
            );
            if rc < ro - 0.02 {
                wins.push(line);
            } else if rc > ro + 0.02 {
                losses.push(line);
            }
        }
    }
    if !wins.is_empty() {
        let _ = write!(h, "Closed loop wins in: {}. ", wins.join("; "));
    }
    if !losses.is_empty() {
        let _ = write!(h, "It loses in: {}. ", losses.join("; "));
    }
    let helpless: Vec<&str> = order
        .iter()
        .filter(|s| table[*s].iter().all(|r| r.2 >= 0.97))
        .map(String::as_str)
        .collect();
    if !helpless.is_empty() {
        let _ = write!(
            h,
            "No strategy reduces the peak in: {} (a damper stiffened by current passes a sudden load on).",
            escape(&helpless.join(", "))
        );
    }
    h += "</p>\n";
    h
}
