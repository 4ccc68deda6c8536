//! The study's `index.html`: provenance and settings on the first screen, the key numbers, and
//! every figure inline (no network, no external file) with a caption made from the model and
//! the results and links to its CSV and JSON. No sentence is fixed text about one model: names,
//! frequencies and currents come from the model and the results, and a claim (a cut, a peak
//! moved by the lock-up) is made only where the numbers pass its stated threshold.

mod figures;
mod summary;

use std::fmt::Write as _;
use std::path::Path;

use tordyn_core::modal::band::{BAND_MARGIN, MIN_DAMPER_SHIFT};
use tordyn_core::Model;

pub use summary::{summary, Summary, CUT_FACTOR};

use super::study::StudyRun;

/// An SVG file for inlining: without its XML declaration, scaled to the page width.
fn svg(path: &Path) -> anyhow::Result<String> {
    let text = std::fs::read_to_string(path)?;
    let body = match text.find("<svg") {
        Some(k) => &text[k..],
        None => &text,
    };
    Ok(body.replacen(
        "<svg",
        "<svg class=\"figure\" preserveAspectRatio=\"xMidYMin meet\"",
        1,
    ))
}

/// `x` with `digits` decimals, or "-" when not finite (never "NaN" in the report).
pub(super) fn number(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:.digits$}")
    } else {
        "-".into()
    }
}

/// A JSON number with `digits` decimals, or "-" when absent.
fn json_number(v: &serde_json::Value, digits: usize) -> String {
    number(v.as_f64().unwrap_or(f64::NAN), digits)
}

/// A frequency for a sentence: 2 decimals below 1 kHz, none above.
pub(super) fn hz(f: f64) -> String {
    if f.abs() < 1000.0 {
        format!("{} Hz", number(f, 2))
    } else {
        format!("{} Hz", number(f, 0))
    }
}

/// "a", "a and b", "a, b and c".
pub(super) fn list(items: &[String]) -> String {
    match items {
        [] => "none".into(),
        [one] => one.clone(),
        [rest @ .., last] => format!("{} and {last}", rest.join(", ")),
    }
}

pub(super) fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Plain text for the page: escaped, with `name` spans set as code.
pub(super) fn rich(text: &str) -> String {
    let escaped = escape(text);
    let mut out = String::with_capacity(escaped.len());
    for (k, part) in escaped.split('`').enumerate() {
        if k % 2 == 1 {
            let _ = write!(out, "<code>{part}</code>");
        } else {
            out += part;
        }
    }
    out
}

/// The CSV and JSON files beside a figure whose names start with `prefix`, as links relative
/// to the report.
fn data_links(out: &Path, figure: &str, prefix: &str) -> String {
    let dir = Path::new(figure).parent().unwrap_or(Path::new(""));
    let mut names: Vec<String> = std::fs::read_dir(out.join(dir))
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(prefix) && (n.ends_with(".csv") || n.ends_with(".json")))
        .collect();
    names.sort();
    let links: Vec<String> = names
        .iter()
        .map(|n| {
            let rel = format!("{}/{n}", dir.display());
            format!("<a href=\"{0}\">{0}</a>", escape(&rel))
        })
        .collect();
    format!("<p class=\"data\">Data: {}</p>\n", links.join(", "))
}

/// Why the band is what it is, for the settings table.
fn band_reason(study: &StudyRun) -> String {
    let b = &study.band;
    let top = b.modes.iter().find(|m| m.free_hz == b.top_mode_hz);
    match top {
        Some(m) if b.damper_acts => format!(
            "{:.2} x mode {} ({}), the highest mode the rings move by at least {:.0} % between free and locked ({:.1} %)",
            BAND_MARGIN,
            m.mode,
            hz(m.free_hz),
            100.0 * MIN_DAMPER_SHIFT,
            100.0 * m.shift
        ),
        Some(m) => format!(
            "the rings move no mode by {:.0} %: {:.2} x the lowest mode ({})",
            100.0 * MIN_DAMPER_SHIFT,
            BAND_MARGIN,
            hz(m.free_hz)
        ),
        None => "from the model's modes".into(),
    }
}

/// Provenance, settings and steps: the first screen.
fn header(model: &Model, study: &StudyRun, s: &Summary) -> anyhow::Result<String> {
    let mut h = String::from("<h2>Provenance</h2>\n<table class=\"left\">\n");
    let p = &study.provenance;
    let row = |h: &mut String, k: &str, v: &str| {
        let _ = writeln!(h, "<tr><th>{k}</th><td>{v}</td></tr>");
    };
    row(&mut h, "tool", &escape(&p.tool));
    row(&mut h, "date (UTC)", &escape(&p.date_utc));
    row(
        &mut h,
        "command line",
        &format!("<code>{}</code>", escape(&p.command_line)),
    );
    for f in &p.inputs {
        row(
            &mut h,
            &format!("{} file", escape(f.role)),
            &format!(
                "<code>{}</code>, SHA-256 <code>{}</code>",
                escape(&f.path),
                f.sha256
            ),
        );
    }
    h += "</table>\n<h2>Settings</h2>\n<table class=\"left\"><tr><th>setting</th><th>value</th><th>from</th></tr>\n";
    let st = &study.settings;
    let origin = |key: &str, model_reason: String| match st.origin(key) {
        "study file" => "study file".to_string(),
        _ => format!("model: {model_reason}"),
    };
    let (lo, hi) = crate::commands::study::current_range_a(model);
    let settings: [(&str, String, String); 5] = [
        (
            "band_hz",
            format!("{} to {} Hz", st.band_hz[0], st.band_hz[1]),
            origin("band_hz", band_reason(study)),
        ),
        (
            "frequency_step_hz",
            format!("{} Hz", st.frequency_step_hz),
            origin(
                "frequency_step_hz",
                "the band's grid step (a hundredth of the lowest mode, rounded down to 1, 2 or 5 x 10^k Hz), widened on its grid to at most 600 frequencies".into(),
            ),
        ),
        (
            "currents_a",
            format!(
                "{} A",
                st.currents_a
                    .iter()
                    .map(|c| c.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            origin(
                "currents_a",
                format!(
                    "round steps over {} to {} A, the range every damper's characteristic admits",
                    lo, hi
                ),
            ),
        ),
        (
            "sensors",
            if st.sensors.is_empty() {
                escape(&s.sensor)
            } else {
                escape(&st.sensors.join(", "))
            },
            origin("sensors", "the first torque sensor".into()),
        ),
        (
            "load_amplitude_nm",
            st.load_amplitude_nm
                .map_or("the model's load".into(), |a| format!("{a} N m")),
            origin("load_amplitude_nm", "the model's load".into()),
        ),
    ];
    for (k, v, o) in settings {
        writeln!(
            h,
            "<tr><td><code>{k}</code></td><td>{v}</td><td>{}</td></tr>",
            escape(&o)
        )?;
    }
    h += "</table>\n<h2>Steps</h2>\n<ol>\n";
    for step in &study.steps {
        match &step.skipped_because {
            None => writeln!(h, "<li>{}</li>", escape(&step.title))?,
            Some(why) => writeln!(
                h,
                "<li class=\"skipped\">{}: left out, {}</li>",
                escape(&step.title),
                escape(why)
            )?,
        }
    }
    h += "</ol>\n";
    Ok(h)
}

/// The sentence on the open-loop optimum: a cut, or by how little and why.
fn optimum_verdict(s: &Summary) -> String {
    let o = &s.optimum;
    if let Some(reason) = o["reason"].as_str() {
        return format!("No current realizes the optimum: {reason}.");
    }
    let r = o["reduction"].as_f64().unwrap_or(f64::NAN);
    if s.optimum_is_cut {
        return format!(
            "The optimum d0 cuts the worst-case FRF at `{}` by {}x.",
            s.sensor,
            number(r, 2)
        );
    }
    let mut text = format!(
        "The optimum d0 lowers the worst-case FRF at `{}` only by {}x ({:.0} %), below the factor {} this report calls a cut",
        s.sensor,
        number(r, 2),
        100.0 * (1.0 - 1.0 / r),
        number(CUT_FACTOR, 2)
    );
    if let Some(m) = s.passive_peak_mode.as_ref().filter(|m| !m.of_interest) {
        text += &format!(
            ": the passive peak is mode {} ({} with free rings, {} locked), which the rings move by only {:.1} %, too little for any current to damp it",
            m.mode,
            hz(m.free_hz),
            hz(m.locked_hz),
            100.0 * m.shift
        );
    }
    text + "."
}

/// The optimum table (ideal drive and, when run, the motor in the loop) and its verdict.
fn optimum_table(s: &Summary) -> anyhow::Result<String> {
    let mut optima = vec![("ideal drive", &s.optimum)];
    if let Some(m) = &s.optimum_with_motor {
        optima.push(("motor in the loop", m));
    }
    let mut h = String::from("<table><tr><th>open-loop optimum, eq. (5.1)</th>");
    for (label, _) in &optima {
        write!(h, "<th>{label}</th>")?;
    }
    h += "</tr>\n";
    type Cell = dyn Fn(&serde_json::Value) -> String;
    let rows: [(&str, &Cell); 5] = [
        ("optimal damping d0 per damper [N m s/rad]", &|o| {
            json_number(&o["optimal_damping_nms_per_rad"], 3)
        }),
        ("current i0 realizing it [A]", &|o| match (
            o["current_extrapolated"].as_bool(),
            o["reason"].as_str(),
        ) {
            (_, Some(reason)) => format!("none: {}", escape(reason)),
            (Some(true), _) => format!("{} (extrapolated)", json_number(&o["current_a"], 3)),
            _ => json_number(&o["current_a"], 3),
        }),
        ("max FRF, passive (lowest current)", &|o| {
            format!(
                "{} at {} Hz",
                json_number(&o["passive_max_frf"], 3),
                json_number(&o["passive_peak_frequency_hz"], 2)
            )
        }),
        ("max FRF at the optimum", &|o| {
            format!(
                "{} at {} Hz",
                json_number(&o["min_max_frf"], 3),
                json_number(&o["peak_frequency_hz"], 2)
            )
        }),
        ("FRF reduction factor", &|o| {
            format!("{}x", json_number(&o["reduction"], 2))
        }),
    ];
    for (name, cell) in rows {
        write!(h, "<tr><td>{name}</td>")?;
        for (_, o) in &optima {
            write!(h, "<td>{}</td>", cell(o))?;
        }
        h += "</tr>\n";
    }
    let input = s.optimum["input"].as_str().unwrap_or("-");
    writeln!(
        h,
        "</table>\n<p class=\"note\">FRF: torque at <code>{}</code> per N m applied at station <code>{}</code>, friction neglected.</p>\n<p>{}</p>",
        escape(&s.sensor),
        escape(input),
        rich(&optimum_verdict(s))
    )?;
    Ok(h)
}

/// The sweep's peaks per sensor and current.
fn sweep_table(s: &Summary, study: &StudyRun) -> anyhow::Result<String> {
    let mut h = String::from("<table><tr><th>resonance peak (nonlinear, with friction)</th>");
    for c in &study.settings.currents_a {
        write!(h, "<th>{c} A</th>")?;
    }
    h += "<th>lowest current &rarr; best</th></tr>\n";
    for p in &s.sweep {
        let unit = match p.unit.as_str() {
            "nm" => "N m",
            "rad_s" => "rad/s",
            _ => "rad",
        };
        write!(h, "<tr><td>{} [{unit}]</td>", escape(&p.sensor))?;
        for k in &p.peaks {
            write!(
                h,
                "<td>{} at {} Hz</td>",
                number(k.amplitude, 3),
                number(k.frequency_hz, 1)
            )?;
        }
        writeln!(
            h,
            "<td>{}x{}</td></tr>",
            number(p.reduction, 2),
            if p.is_cut { " (cut)" } else { "" }
        )?;
    }
    h += "</table>\n<p class=\"note\">Amplitude at the load frequency by FFT over whole periods of the periodic steady state.</p>\n";
    Ok(h)
}

/// The page.
pub fn html(model: &Model, out: &Path, study: &StudyRun, s: &Summary) -> anyhow::Result<String> {
    let mut h = String::new();
    let title = format!("tordyn study: {}", escape(&model.name));
    write!(h, "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{title}</title>\n<style>\
body{{font-family:'DejaVu Sans',Arial,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45}}\
h1{{font-size:1.6em}} h2{{font-size:1.25em;margin-top:2em;border-bottom:1px solid #ccc}}\
table{{border-collapse:collapse;margin:0.5em 0}} td,th{{border:1px solid #bbb;padding:0.25em 0.6em;text-align:right}}\
th{{background:#f0f0f0}} td:first-child,th:first-child{{text-align:left}} table.left td,table.left th{{text-align:left}}\
code{{font-size:0.9em;word-break:break-all}} td:first-child code{{white-space:nowrap;word-break:normal}} li.skipped{{color:#777}}\
svg.figure{{width:100%;height:auto;display:block;margin:0.5em 0 0.3em}} .note,.data{{color:#555;font-size:0.92em}} .data{{margin-bottom:1.5em}}\
</style></head><body>\n<h1>{title}</h1>\n<p>{}</p>\n", escape(&model.description))?;
    h += &header(model, study, s)?;
    h += "<h2>Key numbers</h2>\n<table><tr><th>natural frequency (exact, hybrid)</th><th>rings free</th><th>rings locked</th><th>shift</th><th>damper acts (shift &ge; 5 %)</th></tr>\n";
    for m in study.band.modes.iter().take(4) {
        writeln!(
            h,
            "<tr><td>mode {}</td><td>{}</td><td>{}</td><td>{:.1} %</td><td>{}</td></tr>",
            m.mode,
            hz(m.free_hz),
            hz(m.locked_hz),
            100.0 * m.shift,
            if m.of_interest { "yes" } else { "no" }
        )?;
    }
    h += "</table>\n";
    h += &optimum_table(s)?;
    h += &sweep_table(s, study)?;
    if study.machines {
        let st = super::study::read_json(&out.join("startup/startup.json"))?;
        if st["starts"] == false {
            let c = &st["start_capability"];
            writeln!(
                h,
                "<p><b>The motor does not start</b>: its direct-on-line starting torque of {} N m is below the loads' mean torque of {} N m; after the run the train turns at {} rpm (operating point {} rpm). The start-up figure shows a stall, not a run-up.</p>",
                json_number(&c["starting_torque_nm"], 1),
                json_number(&c["load_torque_nm"], 1),
                json_number(&st["final_speed_rpm"], 1),
                json_number(&st["operating_point"]["speed_rpm"], 1),
            )?;
        } else {
            writeln!(
            h,
            "<p>Operating point: {} rpm (motor slip {}); direct-on-line start-up reaches 95 % of it in {} s with a peak motor torque of {} N m.</p>",
            json_number(&st["operating_point"]["speed_rpm"], 1),
            json_number(&st["operating_point"]["drives"][0][2], 4),
            json_number(&st["time_to_95_percent_speed_s"], 3),
            json_number(&st["peak_motor_torque_nm"], 1),
        )?;
        }
    }
    for f in figures::figures(model, out, study, s) {
        write!(
            h,
            "<h2>{}</h2>\n<p>{}</p>\n{}\n{}",
            escape(&f.title),
            rich(&f.caption),
            svg(&out.join(&f.file))?,
            data_links(out, &f.file, "")
        )?;
    }
    if let Some(section) = super::study::closed_loop::section(out, svg)? {
        h += &section;
        h += &data_links(out, "control/comparison.svg", "control_runs");
    }
    h += "<p class=\"note\">Every number above is also in study.json; every figure's data are linked below it. Generated by tordyn.</p>\n\
<script>/* The page's full height, for a screenshot of all of it (scripts/report-screenshot.sh). */\
document.documentElement.dataset.fullHeight=document.documentElement.scrollHeight;</script>\n</body></html>\n";
    Ok(h)
}
