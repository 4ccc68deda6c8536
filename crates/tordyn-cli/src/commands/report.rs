//! The study's `index.html`: every figure inline (no network, no external file), a sentence
//! or two on each, and the key numbers read back from the steps' JSON results.

use std::fmt::Write as _;
use std::path::Path;

use tordyn_core::Model;

use super::study::{read_json, StudySettings};

/// Elastic natural frequencies (rigid mode dropped), Hz, from a modes.json.
fn frequencies(dir: &Path) -> anyhow::Result<Vec<f64>> {
    let v = read_json(&dir.join("modes.json"))?;
    Ok(v["modes"]
        .as_array()
        .map(|m| {
            m.iter()
                .filter_map(|x| x["frequency_hz"].as_f64())
                .filter(|f| *f > 1e-6)
                .collect()
        })
        .unwrap_or_default())
}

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

/// One cell of the optimum table, from an optimum.json.
type Cell = dyn Fn(&serde_json::Value) -> String;

/// A JSON number with `digits` decimals, or "-" when absent (never "NaN" in the report).
fn number(v: &serde_json::Value, digits: usize) -> String {
    v.as_f64()
        .filter(|x| x.is_finite())
        .map_or("-".to_string(), |x| format!("{x:.digits$}"))
}

pub(super) fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// The numbers of a JSON array (empty if it is none).
fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .into_iter()
        .flatten()
        .filter_map(|x| x.as_f64())
        .collect()
}

/// Peak amplitude per (sensor, current) of the sweep.
fn sweep_peaks(out: &Path) -> anyhow::Result<Vec<(String, f64, f64, f64)>> {
    let v = read_json(&out.join("sweep/sweep.json"))?;
    let mut peaks = Vec::new();
    for c in v["curves"].as_array().into_iter().flatten() {
        let (Some(sensor), Some(current)) = (c["sensor"].as_str(), c["current_a"].as_f64()) else {
            continue;
        };
        let amplitude = ["amplitude_nm", "amplitude_rad_s", "amplitude_rad"]
            .iter()
            .find(|k| c.get(**k).is_some())
            .map_or(&serde_json::Value::Null, |k| &c[*k]);
        let (f, a) = (floats(&c["frequency_hz"]), floats(amplitude));
        if let Some((k, peak)) = a.iter().enumerate().max_by(|x, y| x.1.total_cmp(y.1)) {
            peaks.push((sensor.to_string(), current, *peak, f[k]));
        }
    }
    Ok(peaks)
}

pub fn html(
    model: &Model,
    out: &Path,
    settings: &StudySettings,
    machines: bool,
) -> anyhow::Result<String> {
    let opt = read_json(&out.join("optimize/optimum.json"))?;
    let mut h = String::new();
    let title = format!("tordyn study: {}", escape(&model.name));
    write!(h, "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{title}</title>\n<style>\
body{{font-family:'DejaVu Sans',Arial,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45}}\
h1{{font-size:1.6em}} h2{{font-size:1.25em;margin-top:2em;border-bottom:1px solid #ccc}}\
table{{border-collapse:collapse;margin:0.5em 0}} td,th{{border:1px solid #bbb;padding:0.25em 0.6em;text-align:right}}\
th{{background:#f0f0f0}} td:first-child,th:first-child{{text-align:left}}\
svg.figure{{width:100%;height:auto;display:block;margin:0.5em 0 1.5em}} .note{{color:#555;font-size:0.92em}}\
</style></head><body>\n<h1>{title}</h1>\n<p>{}</p>\n", escape(&model.description))?;
    // Key numbers.
    h += "<h2>Key numbers</h2>\n<table><tr><th>natural frequency</th><th>FEM, rings free</th><th>hybrid, rings free</th><th>FEM, rings locked</th><th>hybrid, rings locked</th></tr>\n";
    let sets: Vec<Vec<f64>> = ["fem-free", "hybrid-free", "fem-locked", "hybrid-locked"]
        .iter()
        .map(|s| frequencies(&out.join(format!("modes-{s}"))))
        .collect::<anyhow::Result<_>>()?;
    for k in 0..3 {
        write!(h, "<tr><td>mode {}</td>", k + 1)?;
        for s in &sets {
            match s.get(k) {
                Some(f) => write!(h, "<td>{f:.3} Hz</td>")?,
                None => h += "<td>-</td>",
            }
        }
        h += "</tr>\n";
    }
    h += "</table>\n";
    // The optimum for an ideal drive (the paper's FRF) and, with machines, with the motor's
    // linearized impedance in the loop.
    let mut optima = vec![("ideal drive", opt)];
    let with_motor = out.join("optimize-motors/optimum.json");
    if machines && with_motor.exists() {
        optima.push(("motor in the loop", read_json(&with_motor)?));
    }
    h += "<table><tr><th>open-loop optimum, eq. (5.1)</th>";
    for (label, _) in &optima {
        write!(h, "<th>{label}</th>")?;
    }
    h += "</tr>\n";
    let rows: [(&str, &Cell); 5] = [
        ("optimal damping d0 per damper [N m s/rad]", &|o| {
            number(&o["optimal_damping_nms_per_rad"], 3)
        }),
        ("current i0 realizing it [A]", &|o| match (
            o["current_extrapolated"].as_bool(),
            o["reason"].as_str(),
        ) {
            (_, Some(reason)) => format!("none: {}", escape(reason)),
            (Some(true), _) => format!("{} (extrapolated)", number(&o["current_a"], 3)),
            _ => number(&o["current_a"], 3),
        }),
        ("max FRF, passive (0 A)", &|o| {
            format!(
                "{} at {} Hz",
                number(&o["passive_max_frf"], 3),
                number(&o["passive_peak_frequency_hz"], 2)
            )
        }),
        ("max FRF at the optimum", &|o| {
            format!(
                "{} at {} Hz",
                number(&o["min_max_frf"], 3),
                number(&o["peak_frequency_hz"], 2)
            )
        }),
        ("FRF reduction factor", &|o| {
            format!("{}x", number(&o["reduction"], 2))
        }),
    ];
    for (name, cell) in rows {
        write!(h, "<tr><td>{name}</td>")?;
        for (_, o) in &optima {
            write!(h, "<td>{}</td>", cell(o))?;
        }
        h += "</tr>\n";
    }
    writeln!(
        h,
        "</table>\n<p class=\"note\">FRF: torque at {} per N m at the brake, friction neglected.</p>",
        escape(optima[0].1["peak_sensor"].as_str().unwrap_or("-"))
    )?;
    let peaks = sweep_peaks(out)?;
    h += "<table><tr><th>resonance amplitude (nonlinear, with friction)</th>";
    for c in &settings.currents_a {
        write!(h, "<th>{c} A</th>")?;
    }
    h += "<th>reduction 0 A &rarr; best</th></tr>\n";
    let mut names: Vec<&str> = Vec::new();
    for p in &peaks {
        if !names.contains(&p.0.as_str()) {
            names.push(p.0.as_str());
        }
    }
    for name in names {
        let row: Vec<&(String, f64, f64, f64)> = peaks.iter().filter(|p| p.0 == name).collect();
        write!(h, "<tr><td>{}</td>", escape(name))?;
        for p in &row {
            write!(h, "<td>{:.3} at {:.1} Hz</td>", p.2, p.3)?;
        }
        let passive = row.iter().find(|p| p.1 == 0.0).map(|p| p.2);
        let best = row.iter().map(|p| p.2).fold(f64::INFINITY, f64::min);
        match passive {
            Some(p) => writeln!(h, "<td>{:.2}x</td></tr>", p / best)?,
            None => h += "<td>-</td></tr>\n",
        }
    }
    h += "</table>\n<p class=\"note\">Torques in N m (speed sensors in rad/s), amplitude at the load frequency by FFT over whole periods of the periodic steady state.</p>\n";
    if machines {
        let s = read_json(&out.join("startup/startup.json"))?;
        writeln!(
            h,
            "<p>Operating point: {} rpm (motor slip {}); direct-on-line start-up reaches 95 % of it in {} s with a peak motor torque of {} N m.</p>",
            number(&s["operating_point"]["speed_rpm"], 1),
            number(&s["operating_point"]["drives"][0][2], 4),
            number(&s["time_to_95_percent_speed_s"], 3),
            number(&s["peak_motor_torque_nm"], 1),
        )?;
    }
    let figures: Vec<(&str, &str, String)> = vec![
        ("Mode shapes, rings free (hybrid model)", "Angle of every station in the lowest modes from the exact eigenfunctions of the continuous macro-elements. The damper rings are free, coupled to the shaft only through the fluid.", "modes-hybrid-free/modes.svg".into()),
        ("Mode shapes, rings locked", "The same with the rings stuck to the shaft (the lock-up at high current): the added inertia lowers the first two frequencies.", "modes-hybrid-locked/modes.svg".into()),
        ("FEM against the hybrid model", "Relative error of the finite-element frequencies against the exact ones as the mesh is refined; the slope shows the method's second order.", "compare/compare.svg".into()),
        ("MR damper characteristics (paper Figs. 4-5)", "Friction torque and viscous coefficient against coil current, as identified for the LORD RD-2087-01; dashed parts are extrapolated beyond the table.", "damper/damper_characteristic.svg".into()),
        ("Damper torque against slip speed", "Eq. (2.1) at several currents: the friction step M_F(i) plus the viscous slope d(i).", "damper/damper_torque.svg".into()),
        ("Frequency response over frequency and damping (paper Fig. 7)", "Linear FRF at the sensor as a function of load frequency and damper coefficient: small d leaves the free-ring resonances, large d locks the rings; between lies the optimum.", "frf/frf_surface.svg".into()),
        ("Root locus of the optimum", "Damped natural frequencies as the damper coefficient grows: the modes move from the free-ring to the locked-ring frequencies, with the most damping near d0.", "optimize/root_locus.svg".into()),
        ("Time histories at resonance (paper Figs. 8-9)", "Dynamic torques under harmonic brake excitation at the passive resonance, for 0 A, 0.5 A and the optimum current, with exact stick-slip of the rings.", "simulate/simulate.svg".into()),
        ("Amplitude characteristics (paper Figs. 10-11)", if machines {
            "Steady-state amplitude at the load frequency against load frequency for each current, with the motor and the brake machine in the loop: the 0-3 Hz electro-mechanical interaction, the resonance cut by the optimal current, and the lock-up at high current that moves the peaks down. The last panel is the motor's own torque at the load frequency."
        } else {
            "Steady-state amplitude at the load frequency against load frequency for each current, with an ideal drive (the model has no asynchronous motor): the resonance cut by the optimal current, and the lock-up at high current that moves the peaks down."
        }, "sweep/sweep.svg".into()),
    ];
    let mut figures = figures;
    if machines {
        figures.push(("Direct-on-line start-up", "The motor switched on at standstill against the brake's mean torque: speed, electro-magnetic torque (eq. 4.1), stator current, and the torques in the train as the run-up passes the resonances.", "startup/startup.svg".into()));
    }
    for (name, text, file) in &figures {
        let path = out.join(file);
        if !path.exists() {
            continue;
        }
        write!(
            h,
            "<h2>{}</h2>\n<p>{}</p>\n{}\n",
            escape(name),
            escape(text),
            svg(&path)?
        )?;
    }
    if let Some(section) = super::study::closed_loop::section(out, svg)? {
        h += &section;
    }
    h += "<p class=\"note\">Every figure's data are in CSV and JSON beside it in the study directory. Generated by tordyn.</p>\n</body></html>\n";
    Ok(h)
}
