//! `tordyn simulate MODEL --start-up`: the motor switched on at standstill (direct on line, or
//! along its V/f ramp) against the brake's mean torque, through the train's resonances.

use anyhow::Context;
use tordyn_core::integration::steady::damper_parameters;
use tordyn_core::integration::{simulate, SimOptions, Start};
use tordyn_core::limits::readable;
use tordyn_core::model::SensorKind;
use tordyn_core::motor::{model_drives, operating_point_on};
use tordyn_core::signal::excitation::TimeFunction;
use tordyn_core::Model;

use super::simulate::SimulateArgs;
use super::structure::{build, full_loads, DriveKind};
use crate::output::plot::chart::{self, Axes, Series};
use crate::output::{self, OutputFile};
use crate::InputError;

pub fn run(args: &SimulateArgs, model: &Model) -> anyhow::Result<()> {
    if args.drive.resolve(model)? != DriveKind::Machines {
        return Err(InputError(
            "--start-up needs the machines in the loop: a [[motor]] with kind = \"asynchronous\""
                .into(),
        )
        .into());
    }
    let duration = args.duration.unwrap_or(1.0);
    if !(duration > 0.0 && duration <= super::values::MAX_DURATION_S) {
        return Err(InputError(format!(
            "need 0 < --duration <= {:e} s",
            super::values::MAX_DURATION_S
        ))
        .into());
    }
    let current = args.current.first().copied().unwrap_or(0.0);
    let (mf, d, extrapolated) = damper_parameters(model, current)
        .map_err(|e| InputError(format!("--current {current}: {e}")))?;
    let top_hz = super::band::time_domain_top_hz(model, "simulate --startup")?;
    let structure = build(model, args.structure, top_hz, 12)?;
    // The brake holds its programmed mean torque; the harmonic part is left out of a start-up.
    let loads: Vec<TimeFunction> = full_loads(model, &args.model, None)?
        .into_iter()
        .map(|f| TimeFunction::Constant {
            torque_nm: f.mean_nm(),
        })
        .collect();
    let (drives, excitations) = model_drives(model, &loads);
    let op = operating_point_on(structure.as_ref(), &drives, &excitations)
        .map_err(|e| InputError(format!("operating point: {e}")))?;
    // 200 steps per period of the highest mode that matters (150 Hz band, 1.5x margin).
    let dt = 1.0 / (225.0 * 200.0);
    let options = SimOptions {
        steady: None,
        dt_s: dt,
        duration_s: duration,
        record_every: 4,
        start: Start::Rest,
        friction_nm: mf,
        viscous_nms_per_rad: d,
        coupling: args.drive.coupling(),
    };
    let h = simulate(model, structure.as_ref(), &excitations, &drives, &options)
        .context("start-up simulation failed")?;
    let motor = &h.drives[0];
    let rpm: Vec<f64> = motor
        .speed_rad_s
        .iter()
        .map(|w| w * 30.0 / std::f64::consts::PI)
        .collect();
    let reach = rpm
        .iter()
        .position(|r| *r >= 0.95 * op.speed_rpm)
        .map(|k| h.time_s[k]);
    let torque_sensors: Vec<usize> = (0..model.sensors.len())
        .filter(|&k| matches!(model.sensors[k].kind, SensorKind::Torque { .. }))
        .collect();
    let csv = output::csv_string(|w| {
        let mut header = vec![
            "time_s".to_string(),
            "motor_speed_rpm".into(),
            "motor_torque_nm".into(),
            "stator_current_peak_a".into(),
        ];
        header.extend(
            h.drives
                .iter()
                .skip(1)
                .map(|d| format!("drive_torque_{}_nm", d.name)),
        );
        header.extend(model.sensors.iter().map(|s| s.name.clone()));
        w.write_record(&header)?;
        for k in 0..h.time_s.len() {
            let mut row = vec![
                format!("{:.9e}", h.time_s[k]),
                format!("{:.9e}", rpm[k]),
                format!("{:.9e}", motor.torque_nm[k]),
                format!("{:.9e}", motor.stator_current_a[k]),
            ];
            row.extend(
                h.drives
                    .iter()
                    .skip(1)
                    .map(|d| format!("{:.9e}", d.torque_nm[k])),
            );
            row.extend(h.sensors.iter().map(|(_, y)| format!("{:.9e}", y[k])));
            w.write_record(&row)?;
        }
        Ok(())
    })?;
    let peaks: Vec<serde_json::Value> = torque_sensors
        .iter()
        .map(|&k| {
            let (name, y) = &h.sensors[k];
            let peak = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            serde_json::json!({ "sensor": name, "peak_abs_nm": peak, "final_nm": y.last() })
        })
        .collect();
    // A motor whose starting torque is below the load's does not start: the run is a stall
    // (or the train turning backwards), and it is called that, not a run-up.
    let capability = tordyn_core::motor::start_capability(model);
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "model": model.name, "structural_model": args.structure.as_str(), "coupling": args.drive.coupling(),
        "current_a": current, "extrapolated": extrapolated, "dt_s": dt, "duration_s": duration,
        "operating_point": op, "time_to_95_percent_speed_s": reach,
        "starts": capability.is_none_or(|c| c.starts()), "start_capability": capability,
        "final_speed_rpm": rpm.last(), "peak_motor_torque_nm": motor.torque_nm.iter().fold(f64::MIN, |m, v| m.max(*v)),
        "peak_stator_current_a": motor.stator_current_a.iter().fold(0.0f64, |m, v| m.max(*v)),
        "sensors": peaks, "stick_slip_events": h.events.len(), "energy": h.energy,
    }))?;
    // At most ~4000 points per curve in the figure (the CSV keeps every recorded sample).
    let stride = (h.time_s.len() / 4000).max(1);
    let line = |label: &str, y: &[f64]| {
        let points = h
            .time_s
            .iter()
            .zip(y)
            .step_by(stride)
            .map(|(t, v)| (*t, *v))
            .collect();
        Series::line(label, points)
    };
    let mut panels = vec![
        (
            Axes::new(
                format!(
                    "{}: direct-on-line start-up, motor speed (operating point {:.1} rpm)",
                    model.name, op.speed_rpm
                ),
                "Time [s]",
                "Speed [rpm]",
            ),
            vec![line("motor speed", &rpm)],
        ),
        (
            Axes::new(
                "Electro-magnetic torque of the motor (eq. 4.1)",
                "Time [s]",
                "Torque [N m]",
            ),
            vec![line("motor torque", &motor.torque_nm)],
        ),
        (
            Axes::new(
                "Stator current (space-vector magnitude = phase peak)",
                "Time [s]",
                "Current [A]",
            ),
            vec![line("stator current", &motor.stator_current_a)],
        ),
    ];
    panels.push((
        Axes::new("Torques in the train", "Time [s]", "Torque [N m]"),
        torque_sensors
            .iter()
            .map(|&k| line(&h.sensors[k].0, &h.sensors[k].1))
            .collect(),
    ));
    let files = vec![
        OutputFile::new("startup.csv", csv),
        OutputFile::new("startup.json", json.clone()),
        OutputFile::new("startup.svg", chart::svg((1000, 4 * 330), 1, &panels)?),
    ];
    if !output::deliver(
        args.out.as_deref(),
        &files,
        args.json.then_some(json.as_str()),
    )? {
        return Ok(());
    }
    println!(
        "{} - start-up ({} model, {} coupling, {current} A): {:.1} rpm after {duration} s (operating point {:.1} rpm, 95 % at {}), peak motor torque {:.2} N m, peak stator current {:.1} A",
        model.name,
        args.structure.as_str(),
        args.drive.coupling().name(),
        rpm.last().copied().unwrap_or(0.0),
        op.speed_rpm,
        reach.map_or("-".into(), |t| format!("{t:.3} s")),
        motor.torque_nm.iter().fold(f64::MIN, |m, v| m.max(*v)),
        motor.stator_current_a.iter().fold(0.0f64, |m, v| m.max(*v)),
    );
    if let Some(c) = capability.filter(|c| !c.starts()) {
        println!(
            "  the motor does not start: its starting torque {} N m is below the loads' mean \
             torque {} N m (direct on line); the train ends at {:.1} rpm. Lower the load at \
             standstill or start with a larger starting torque (rotor resistance, V/f ramp)",
            readable(c.starting_torque_nm),
            readable(c.load_torque_nm),
            rpm.last().copied().unwrap_or(0.0)
        );
    }
    for &k in &torque_sensors {
        let (name, y) = &h.sensors[k];
        println!(
            "  {name}: peak |T| {:.2} N m, final {:.3} N m",
            y.iter().fold(0.0f64, |m, v| m.max(v.abs())),
            y.last().copied().unwrap_or(0.0)
        );
    }
    output::say_wrote(
        "startup.csv, startup.json, startup.svg",
        args.out.as_deref(),
    );
    Ok(())
}
