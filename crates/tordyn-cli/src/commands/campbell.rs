//! `tordyn campbell MODEL --speed A:B`: the interference (Campbell) diagram, natural
//! frequencies (rings free and locked) against running speed with the excitation lines, every
//! crossing with its separation margin and the API 684 verdict (library: `campbell`).

use std::path::PathBuf;

use clap::Args;
use tordyn_core::campbell::{crossings, Crossing, Excitation, NaturalFrequency, API_684_MARGIN};
use tordyn_core::modal::{analyze_modes, ModeOptions, StructuralModel};
use tordyn_core::model::MotorKind;
use tordyn_core::Model;

use super::load_model;
use crate::output::plot::chart::{self, Axes, Series};
use crate::output::{self, OutputFile};
use crate::InputError;

#[derive(Args)]
pub struct CampbellArgs {
    /// Model file (TOML).
    pub model: PathBuf,
    /// Operating speed range A:B, rpm (revolutions per minute), 0 < A <= B; e.g. 1420:1500.
    #[arg(long, value_parser = parse_speed)]
    pub speed: (f64, f64),
    /// Shaft orders of the excitation lines (times per revolution), comma list.
    #[arg(long, value_delimiter = ',', default_value = "1,2", value_parser = order)]
    pub orders: Vec<f64>,
    /// Add the electrical excitations of the first asynchronous motor: its supply frequency
    /// and twice it, and twice the slip frequency.
    #[arg(long)]
    pub electrical: bool,
    /// Required separation margin, fraction (API 684: 0.1, i.e. 10 % of the nearest operating
    /// speed).
    #[arg(long, default_value_t = API_684_MARGIN, value_parser = margin)]
    pub margin: f64,
    /// Print the results as JSON to standard output instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Write campbell.csv, campbell.json and campbell.svg into DIR.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// `A:B` in rpm with 0 < A <= B <= 1e6.
pub fn parse_speed(s: &str) -> Result<(f64, f64), String> {
    let bad =
        || format!("`{s}` is not a speed range A:B in rpm with 0 < A <= B <= 1e6 (e.g. 1420:1500)");
    let (a, b) = s.split_once(':').ok_or_else(bad)?;
    let (a, b): (f64, f64) = (
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    );
    if !(a > 0.0 && b >= a && b <= 1e6) {
        return Err(bad());
    }
    Ok((a, b))
}

fn order(s: &str) -> Result<f64, String> {
    let x: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number"))?;
    if !(x > 0.0 && x <= 1000.0) {
        return Err(format!("an order must lie in (0, 1000], found {s}"));
    }
    Ok(x)
}

fn margin(s: &str) -> Result<f64, String> {
    let x: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number"))?;
    if !(0.0..=1.0).contains(&x) {
        return Err(format!(
            "a margin is a fraction in 0 to 1 (0.1 = 10 %), found {s}"
        ));
    }
    Ok(x)
}

/// The operating speed range of the first asynchronous motor, rpm: its nominal speed (full
/// load) to its synchronous speed (no load); without a nominal speed, 95 % of synchronous.
pub fn operating_range_rpm(model: &Model) -> Option<[f64; 2]> {
    model.motors.iter().find_map(|m| match &m.kind {
        MotorKind::Asynchronous { machine, supply } => {
            let sync = 60.0 * supply.steady().1 / machine.pole_pairs as f64;
            let low = m.nominal_speed_rpm.unwrap_or(0.95 * sync).min(sync);
            Some([low, sync])
        }
        _ => None,
    })
}

/// The excitation lines: the orders, and with `electrical` the first asynchronous motor's
/// supply frequency, its second harmonic and twice the slip frequency.
pub fn excitations(
    model: &Model,
    orders: &[f64],
    electrical: bool,
) -> anyhow::Result<Vec<Excitation>> {
    let mut out: Vec<Excitation> = orders.iter().map(|k| Excitation::order(*k)).collect();
    if electrical {
        let (machine, supply) = model
            .motors
            .iter()
            .find_map(|m| match &m.kind {
                MotorKind::Asynchronous { machine, supply } => Some((machine, supply)),
                _ => None,
            })
            .ok_or_else(|| {
                InputError("--electrical needs an asynchronous [[motor]] (its supply frequency and pole pairs)".into())
            })?;
        let f_s = supply.steady().1;
        out.push(Excitation::supply(1, f_s));
        out.push(Excitation::supply(2, f_s));
        out.push(Excitation::twice_slip(f_s, machine.pole_pairs));
    }
    Ok(out)
}

/// The diagram's data: natural frequencies (exact, rings free and locked) below the top of the
/// excitation lines, and the crossings.
pub fn analyse(
    model: &Model,
    range_rpm: [f64; 2],
    excitations: &[Excitation],
    required: f64,
) -> anyhow::Result<(Vec<NaturalFrequency>, Vec<Crossing>, f64, f64)> {
    let max_speed = 1.25 * range_rpm[1];
    let top_hz = excitations
        .iter()
        .map(|e| e.at(0.0).max(e.at(max_speed)))
        .fold(0.0, f64::max);
    let mut naturals = Vec::new();
    for (rings, name) in [
        (tordyn_core::assembly::RingState::Free, "rings free"),
        (tordyn_core::assembly::RingState::Locked, "rings locked"),
    ] {
        let analysis = analyze_modes(
            model,
            &ModeOptions {
                structure: StructuralModel::Hybrid,
                count: model.stations.len() + model.dampers.len() + 1,
                rings,
                mesh: None,
                damped: false,
            },
        )
        .map_err(super::modal_error)?;
        for m in analysis.modes.iter().filter(|m| !m.rigid) {
            if m.frequency_hz <= 1.2 * top_hz || naturals.is_empty() {
                naturals.push(NaturalFrequency {
                    label: format!("mode {} ({name})", m.label()),
                    frequency_hz: m.frequency_hz,
                });
            }
        }
        if model.dampers.is_empty() {
            break;
        }
    }
    let found = crossings(&naturals, excitations, range_rpm, max_speed, required);
    Ok((naturals, found, max_speed, top_hz))
}

fn figure(
    model: &Model,
    naturals: &[NaturalFrequency],
    excitations: &[Excitation],
    found: &[Crossing],
    range_rpm: [f64; 2],
    max_speed: f64,
    required: f64,
) -> anyhow::Result<String> {
    let mut series = Vec::new();
    let mut axes = Axes::new(
        format!(
            "{}: interference (Campbell) diagram, API 684 margin {:.0} %",
            model.name,
            100.0 * required
        ),
        "Running speed [rpm]",
        "Frequency [Hz]",
    );
    for (k, nf) in naturals.iter().enumerate() {
        let locked = nf.label.contains("locked");
        let free_count = naturals
            .iter()
            .filter(|n| !n.label.contains("locked"))
            .count();
        series.push(Series {
            label: format!("{}: {:.2} Hz", nf.label, nf.frequency_hz),
            points: vec![(0.0, nf.frequency_hz), (max_speed, nf.frequency_hz)],
            dashed: locked,
            markers: false,
            color: Some(if locked { k - free_count } else { k } % 5),
        });
    }
    for e in excitations {
        // A falling line (twice slip) ends where it reaches 0 Hz.
        let end = if e.slope_hz_per_rpm < 0.0 {
            (-e.offset_hz / e.slope_hz_per_rpm).min(max_speed)
        } else {
            max_speed
        };
        series.push(Series {
            label: String::new(),
            points: vec![(0.0, e.at(0.0)), (end, e.at(end))],
            dashed: false,
            markers: false,
            color: Some(7),
        });
        // A falling line is named at its start; a rising or flat one at its right end, where
        // the note ends at the plot's edge above the line (a note placed along a rising line
        // sat on it, or beside the next one).
        let note_at = if e.slope_hz_per_rpm < 0.0 { 0.0 } else { end };
        axes.notes.push(((note_at, e.at(note_at)), e.label.clone()));
    }
    let top = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .fold(0.0, f64::max);
    for (k, n) in range_rpm.iter().enumerate() {
        series.push(Series {
            label: if k == 0 {
                format!("operating range {}-{} rpm", range_rpm[0], range_rpm[1])
            } else {
                String::new()
            },
            points: vec![(*n, 0.0), (*n, top)],
            dashed: true,
            markers: false,
            color: Some(5),
        });
    }
    for (pass, color, label) in [
        (true, 2, "crossing, margin met"),
        (false, 3, "crossing, margin not met"),
    ] {
        let points: Vec<(f64, f64)> = found
            .iter()
            .filter(|c| c.pass == pass)
            .filter_map(|c| c.speed_rpm.map(|n| (n, c.natural_hz)))
            .collect();
        if !points.is_empty() {
            series.push(Series {
                label: label.into(),
                points,
                dashed: false,
                markers: true,
                color: Some(color),
            });
        }
    }
    chart::svg((1100, 700), 1, &[(axes, series)])
}

fn csv(found: &[Crossing], required: f64) -> anyhow::Result<String> {
    output::csv_string(|w| {
        w.write_record([
            "natural",
            "natural_hz",
            "excitation",
            "speed_rpm",
            "margin",
            "required_margin",
            "pass",
        ])?;
        for c in found {
            w.write_record([
                c.natural.clone(),
                format!("{}", c.natural_hz),
                c.excitation.clone(),
                c.speed_rpm.map_or(String::new(), |n| format!("{n}")),
                format!("{}", c.margin),
                format!("{required}"),
                c.pass.to_string(),
            ])?;
        }
        Ok(())
    })
}

pub fn run(args: &CampbellArgs) -> anyhow::Result<()> {
    let model = load_model(&args.model)?;
    let range = [args.speed.0, args.speed.1];
    let lines = excitations(&model, &args.orders, args.electrical)?;
    let (naturals, found, max_speed, _) = analyse(&model, range, &lines, args.margin)?;
    let failures = found.iter().filter(|c| !c.pass).count();
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "model": model.name,
        "speed_range_rpm": range,
        "diagram_max_speed_rpm": max_speed,
        "required_margin": args.margin,
        "rule": "API 684: every crossing at least the required margin from the operating speed range (relative to the nearest operating speed); constant lines by their frequency separation",
        "natural_frequencies": naturals,
        "excitations": lines,
        "crossings": found,
        "all_pass": failures == 0,
        "failures": failures,
    }))?;
    if let Some(dir) = &args.out {
        output::write_all(
            dir,
            &[
                OutputFile::new("campbell.csv", csv(&found, args.margin)?),
                OutputFile::new("campbell.json", format!("{json}\n")),
                OutputFile::new(
                    "campbell.svg",
                    figure(
                        &model,
                        &naturals,
                        &lines,
                        &found,
                        range,
                        max_speed,
                        args.margin,
                    )?,
                ),
            ],
        )?;
    }
    if args.json {
        println!("{json}");
        return Ok(());
    }
    println!(
        "{}: Campbell diagram, operating range {}-{} rpm, required margin {:.0} %",
        model.name,
        range[0],
        range[1],
        100.0 * args.margin
    );
    for c in &found {
        println!(
            "  {:<26} x {:<24} {:>10}  margin {:>6.1} %  {}",
            c.natural,
            c.excitation,
            c.speed_rpm.map_or("-".into(), |n| format!("{n:.0} rpm")),
            100.0 * c.margin,
            if c.pass { "pass" } else { "FAIL" }
        );
    }
    println!(
        "{} crossing(s), {failures} below the margin{}",
        found.len(),
        args.out.as_ref().map_or(String::new(), |d| format!(
            "; wrote campbell.csv, campbell.json, campbell.svg to {}",
            d.display()
        ))
    );
    Ok(())
}
