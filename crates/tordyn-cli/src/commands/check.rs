//! `tordyn check MODEL`: validate and summarize.

use std::path::Path;

use tordyn_core::model::{ElementId, SensorKind};

use serde_json::json;
use tordyn_core::limits::readable;

use super::load_model;

pub fn run(path: &Path, json: bool) -> anyhow::Result<()> {
    let model = load_model(path)?;
    // Table loads live in their own files: a missing or malformed one is found here, not later
    // by `simulate`.
    for l in &model.loads {
        if matches!(l.kind, tordyn_core::model::LoadKind::Table { .. }) {
            super::structure::table_load(l, path)?;
        }
    }
    let warnings = warnings(&model);
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&summary(&model, &warnings))?
        );
        return Ok(());
    }
    println!("{}: valid model `{}`", path.display(), model.name);
    if !model.description.is_empty() {
        println!("  {}", model.description);
    }
    println!("stations ({}), in chain order:", model.stations.len());
    for s in &model.stations {
        let fixed = if s.fixed { "  [fixed]" } else { "" };
        println!("  {:<20} x = {:>8.4} m{fixed}", s.name, s.position_m);
    }
    println!("elements ({}):", model.links.len());
    for l in &model.links {
        let (from, to) = (
            &model.stations[l.left].name,
            &model.stations[l.left + 1].name,
        );
        match l.element {
            ElementId::Shaft(i) => {
                let s = &model.shafts[i];
                println!(
                    "  shaft    {:<20} {from} - {to}: l = {} m, k = {:.1} Nm/rad, J = {:.3e} kg m^2, c_e = {:.0} m/s",
                    s.name,
                    s.length_m,
                    s.stiffness_nm_per_rad(),
                    s.total_inertia_kg_m2(),
                    s.wave_speed_m_s()
                );
            }
            ElementId::Coupling(i) => {
                let c = &model.couplings[i];
                println!(
                    "  coupling {:<20} {from} - {to}: k = {:.1} Nm/rad, d = {:.3e} Nms/rad",
                    c.name, c.stiffness_nm_per_rad, c.damping_nms_per_rad
                );
            }
        }
    }
    println!("rigid bodies ({}):", model.rigid_bodies.len());
    for b in &model.rigid_bodies {
        println!(
            "  {:<24} at {:<16} J = {:.5} kg m^2",
            b.name, model.stations[b.station].name, b.inertia_kg_m2
        );
    }
    println!("MR dampers ({}):", model.dampers.len());
    for d in &model.dampers {
        println!(
            "  {:<24} at {:<16} ring J = {:.5} kg m^2, characteristic `{}`",
            d.name,
            model.stations[d.station].name,
            d.ring_inertia_kg_m2,
            model.characteristics[d.characteristic].name
        );
    }
    println!(
        "motors ({}), loads ({})",
        model.motors.len(),
        model.loads.len()
    );
    for m in &model.motors {
        if let tordyn_core::model::MotorKind::ConstantTorque { torque_nm } = m.kind {
            println!(
                "  {:<24} at {:<16} constant torque {} N m (an ideal torque source){}",
                m.name,
                model.stations[m.station].name,
                readable(torque_nm),
                m.nominal_torque_nm.map_or(String::new(), |t| format!(
                    ", nominal torque {} N m",
                    readable(t)
                ))
            );
        }
        if let tordyn_core::model::MotorKind::Asynchronous { machine, supply } = &m.kind {
            let (u, f) = supply.steady();
            let sync_rpm = machine.synchronous_speed_rad_s(f) * 30.0 / std::f64::consts::PI;
            let (sb, tb) = machine.breakdown(u, f);
            let start = machine.circuit(1.0, u, f);
            println!(
                "  {:<24} asynchronous, {} pole pairs, {u} V / {f} Hz: synchronous {sync_rpm:.1} rpm, breakdown {tb:.2} N m at slip {sb:.3}, starting torque {:.2} N m at {:.1} A rms",
                m.name, machine.pole_pairs, start.torque_nm, start.stator_current_a
            );
            if let Some(n) = m.nominal_speed_rpm {
                let c = machine.circuit(1.0 - n / sync_rpm, u, f);
                println!(
                    "  {:<24} at the nominal {n} rpm (T-circuit): {:.3} N m, {:.2} A rms, input {:.0} W{}",
                    "",
                    c.torque_nm,
                    c.stator_current_a,
                    c.input_power_w,
                    m.nominal_torque_nm.map_or(String::new(), |t| format!(" (file: nominal torque {t} N m)"))
                );
            }
        }
    }
    for l in &model.loads {
        use tordyn_core::model::LoadKind as K;
        let what = match &l.kind {
            K::Constant { torque_nm } => format!("constant {} N m", readable(*torque_nm)),
            K::Harmonic {
                torque_nm,
                amplitude_nm,
                frequency_hz,
            } => format!(
                "{} N m + {} N m sin(2 pi {} Hz t)",
                readable(*torque_nm),
                readable(*amplitude_nm),
                readable(*frequency_hz)
            ),
            K::Step {
                torque_nm,
                time_s,
                after_nm,
            } => format!(
                "step from {} to {} N m at {} s",
                readable(*torque_nm),
                readable(*after_nm),
                readable(*time_s)
            ),
            K::Chirp {
                torque_nm,
                amplitude_nm,
                f0_hz,
                f1_hz,
                duration_s,
            } => format!(
                "{} N m + chirp {} N m, {} to {} Hz in {} s",
                readable(*torque_nm),
                readable(*amplitude_nm),
                readable(*f0_hz),
                readable(*f1_hz),
                readable(*duration_s)
            ),
            K::Table { file } => format!("table {file}"),
        };
        println!(
            "  {:<24} at {:<16} load: {what}{}",
            l.name,
            model.stations[l.station].name,
            if l.machine.is_some() {
                " (from a field-oriented load machine)"
            } else {
                ""
            }
        );
    }
    println!("sensors ({}):", model.sensors.len());
    for s in &model.sensors {
        let what = match s.kind {
            SensorKind::Torque {
                element,
                position_m,
            } => format!(
                "torque in {} at {position_m:.4} m",
                model.element_name(element)
            ),
            SensorKind::Angle { station } => format!("angle at {}", model.stations[station].name),
            SensorKind::Speed { station } => format!("speed at {}", model.stations[station].name),
        };
        println!("  {:<24} {what}", s.name);
    }
    println!(
        "total inertia: {:.5} kg m^2 without damper rings, {:.5} kg m^2 with",
        model.total_inertia_kg_m2(false),
        model.total_inertia_kg_m2(true)
    );
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    Ok(())
}

/// The machine figures of an asynchronous motor from its T-equivalent circuit (currents rms).
fn machine_figures(m: &tordyn_core::model::Motor) -> Option<serde_json::Value> {
    let tordyn_core::model::MotorKind::Asynchronous { machine, supply } = &m.kind else {
        return None;
    };
    let (u, f) = supply.steady();
    let sync_rpm = machine.synchronous_speed_rad_s(f) * 30.0 / std::f64::consts::PI;
    let (sb, tb) = machine.breakdown(u, f);
    let start = machine.circuit(1.0, u, f);
    let nominal = m.nominal_speed_rpm.map(|n| {
        let c = machine.circuit(1.0 - n / sync_rpm, u, f);
        json!({ "speed_rpm": n, "torque_nm": c.torque_nm, "stator_current_rms_a": c.stator_current_a, "input_power_w": c.input_power_w })
    });
    Some(json!({
        "pole_pairs": machine.pole_pairs, "phase_voltage_v": u, "supply_frequency_hz": f,
        "synchronous_speed_rpm": sync_rpm, "breakdown_torque_nm": tb, "breakdown_slip": sb,
        "starting_torque_nm": start.torque_nm, "starting_stator_current_rms_a": start.stator_current_a,
        "nominal": nominal,
    }))
}

/// The whole summary as JSON (`check --json`).
fn summary(model: &tordyn_core::Model, warnings: &[String]) -> serde_json::Value {
    let elements: Vec<serde_json::Value> = model
        .links
        .iter()
        .map(|l| {
            let (from, to) = (&model.stations[l.left].name, &model.stations[l.left + 1].name);
            match l.element {
                ElementId::Shaft(i) => {
                    let s = &model.shafts[i];
                    json!({ "kind": "shaft", "name": s.name, "from": from, "to": to, "length_m": s.length_m,
                        "stiffness_nm_per_rad": s.stiffness_nm_per_rad(), "inertia_kg_m2": s.total_inertia_kg_m2(),
                        "wave_speed_m_s": s.wave_speed_m_s() })
                }
                ElementId::Coupling(i) => {
                    let c = &model.couplings[i];
                    json!({ "kind": "coupling", "name": c.name, "from": from, "to": to,
                        "stiffness_nm_per_rad": c.stiffness_nm_per_rad, "damping_nms_per_rad": c.damping_nms_per_rad })
                }
            }
        })
        .collect();
    json!({
        "model": model.name,
        "valid": true,
        "stations": model.stations.iter().map(|s| json!({ "name": s.name, "position_m": s.position_m, "fixed": s.fixed })).collect::<Vec<_>>(),
        "elements": elements,
        "rigid_bodies": model.rigid_bodies.iter().map(|b| json!({ "name": b.name, "station": model.stations[b.station].name, "inertia_kg_m2": b.inertia_kg_m2 })).collect::<Vec<_>>(),
        "dampers": model.dampers.iter().map(|d| json!({ "name": d.name, "station": model.stations[d.station].name, "ring_inertia_kg_m2": d.ring_inertia_kg_m2, "characteristic": model.characteristics[d.characteristic].name })).collect::<Vec<_>>(),
        "motors": model.motors.iter().map(|m| json!({ "name": m.name, "station": model.stations[m.station].name,
            "kind": match m.kind { tordyn_core::model::MotorKind::ConstantTorque { .. } => "constant-torque", _ => "asynchronous" },
            "nominal_torque_nm": m.nominal_torque_nm, "nominal_speed_rpm": m.nominal_speed_rpm, "machine": machine_figures(m) })).collect::<Vec<_>>(),
        "loads": model.loads.iter().map(|l| json!({ "name": l.name, "station": model.stations[l.station].name, "mean_torque_nm": mean_torque_nm(&l.kind) })).collect::<Vec<_>>(),
        "sensors": model.sensors.iter().map(|s| json!({ "name": s.name, "kind": match s.kind { SensorKind::Torque { .. } => "torque", SensorKind::Angle { .. } => "angle", SensorKind::Speed { .. } => "speed" } })).collect::<Vec<_>>(),
        "total_inertia_kg_m2": { "without_rings": model.total_inertia_kg_m2(false), "with_rings": model.total_inertia_kg_m2(true) },
        "warnings": warnings,
    })
}

/// A load's mean torque, N m (a table's mean is not known without reading it: None).
fn mean_torque_nm(kind: &tordyn_core::model::LoadKind) -> Option<f64> {
    kind.time_function().map(|f| f.mean_nm())
}

/// What a valid model may still get wrong: mean torques that do not balance on a free train
/// (it accelerates without bound under ideal drives), and an induction motor that cannot start
/// against, or carry, the loads' mean torque.
fn warnings(model: &tordyn_core::Model) -> Vec<String> {
    use tordyn_core::model::MotorKind;
    let mut out = Vec::new();
    let load_mean: f64 = model
        .loads
        .iter()
        .filter_map(|l| mean_torque_nm(&l.kind))
        .sum();
    let grounded = model.stations.iter().any(|s| s.fixed);
    let machines = model
        .motors
        .iter()
        .any(|m| matches!(m.kind, MotorKind::Asynchronous { .. }));
    if !grounded && !machines {
        let drive: f64 = model
            .motors
            .iter()
            .map(|m| match m.kind {
                MotorKind::ConstantTorque { torque_nm } => torque_nm,
                MotorKind::Asynchronous { .. } => 0.0,
            })
            .sum();
        let net = drive + load_mean;
        let scale = drive.abs().max(load_mean.abs());
        if net.abs() > 1e-9 * scale.max(1e-300) && scale > 0.0 {
            out.push(format!(
                "the mean torques do not balance: motors {} N m, loads {} N m, net {} N m accelerates the free train (time-domain commands remove the means; the FRF is unaffected)",
                readable(drive), readable(load_mean), readable(net)
            ));
        }
    }
    if let (Some(c), [m]) = (
        tordyn_core::motor::start_capability(model),
        &model
            .motors
            .iter()
            .filter(|m| matches!(m.kind, MotorKind::Asynchronous { .. }))
            .collect::<Vec<_>>()[..],
    ) {
        if c.load_torque_nm > c.breakdown_torque_nm {
            out.push(format!("motor `{}` cannot carry the loads' mean torque {} N m: its breakdown torque is {} N m", m.name, readable(c.load_torque_nm), readable(c.breakdown_torque_nm)));
        } else if !c.starts() {
            out.push(format!("motor `{}` cannot start against the loads' mean torque {} N m: its starting torque is {} N m (direct on line)", m.name, readable(c.load_torque_nm), readable(c.starting_torque_nm)));
        }
    }
    out
}
