//! `tordyn check MODEL`: validate and summarize.

use std::path::Path;

use tordyn_core::model::{ElementId, SensorKind};

use super::load_model;

pub fn run(path: &Path) -> anyhow::Result<()> {
    let model = load_model(path)?;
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
        if let tordyn_core::model::MotorKind::Asynchronous { machine, supply } = &m.kind {
            let (u, f) = supply.steady();
            let sync_rpm = machine.synchronous_speed_rad_s(f) * 30.0 / std::f64::consts::PI;
            let (sb, tb) = machine.breakdown(u, f);
            let start = machine.circuit(1.0, u, f);
            println!(
                "  {:<24} asynchronous, {} pole pairs, {u} V / {f} Hz: synchronous {sync_rpm:.1} rpm, breakdown {tb:.2} N m at slip {sb:.3}, starting torque {:.2} N m at {:.1} A",
                m.name, machine.pole_pairs, start.torque_nm, start.stator_current_a
            );
            if let Some(n) = m.nominal_speed_rpm {
                let c = machine.circuit(1.0 - n / sync_rpm, u, f);
                println!(
                    "  {:<24} at the nominal {n} rpm (T-circuit): {:.3} N m, {:.2} A, input {:.0} W{}",
                    "",
                    c.torque_nm,
                    c.stator_current_a,
                    c.input_power_w,
                    m.nominal_torque_nm.map_or(String::new(), |t| format!(" (file: nominal torque {t} N m)"))
                );
            }
        }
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
    Ok(())
}
