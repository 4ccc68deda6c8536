//! The files of `tordyn control` (docs/output-files.md): the metrics table, per-run time
//! histories, the comparison and the ring-inertia study.

use serde_json::json;
use tordyn_core::control::file::{ControlFile, StrategyEntry};
use tordyn_core::Model;

use super::runs::{is_passive, Case, Done, Row};
use super::{figures, ControlArgs};
use crate::output::{self, Fields, OutputFile};

/// Fill `peak_vs_passive`: each row's peak over the passive strategy's at the same factor,
/// scenario and sensor.
pub fn relate_to_passive(rows: &mut [Row], strategies: &[StrategyEntry]) {
    let Some(passive) = strategies.iter().find(|s| is_passive(s)) else {
        return;
    };
    let reference: Vec<(f64, String, String, f64)> = rows
        .iter()
        .filter(|r| r.strategy == passive.name)
        .map(|r| {
            (
                r.ring_inertia_factor,
                r.scenario.clone(),
                r.sensor.clone(),
                r.peak_nm,
            )
        })
        .collect();
    for r in rows.iter_mut() {
        r.peak_vs_passive = reference
            .iter()
            .find(|p| p.0 == r.ring_inertia_factor && p.1 == r.scenario && p.2 == r.sensor)
            .filter(|p| p.3 > 0.0)
            .map(|p| r.peak_nm / p.3);
    }
}

/// The `--json` object and the body of control_runs.json.
pub fn summary(
    model: &Model,
    control: &ControlFile,
    rows: &[Row],
    failed: &[String],
    reference: &str,
) -> serde_json::Value {
    json!({
        "model": model.name,
        "control": control.file,
        // The sensor of the comparison figure: [metrics] reference_sensor, else the first
        // metrics sensor (the one actually used, never null).
        "reference_sensor": reference,
        "dynamic_torque": "T - T_op: T_op is the sensor's torque at the operating point under the mean loads (0 with the ideal drive)",
        "sampling_hz": control.loop_settings.sampling_hz,
        "delay_s": control.loop_settings.delay_s,
        "faults": control.loop_settings.faults,
        "runs": rows,
        "failed": failed,
        // The LQR weights each clipped-optimal strategy designed with (scaled to the train
        // unless the control file set them).
        "lqr_weights": lqr_weights(model, control),
    })
}

/// Every clipped-optimal strategy's LQR weights, as the outputs state them.
pub fn lqr_weights(model: &Model, control: &ControlFile) -> Vec<serde_json::Value> {
    control
        .strategies
        .iter()
        .filter_map(|e| {
            let settings = tordyn_core::control::runs::loop_for_strategy(
                control,
                e,
                &control.loop_settings,
                model.dampers.len(),
            );
            tordyn_core::control::registry::lqr_weights(e, model, &settings).map(|(energy, torque, scaled)| {
                json!({
                    "strategy": e.name,
                    "energy_scale_j": energy,
                    "torque_scale_nm": torque,
                    "from": if scaled { "the train: M_ref the dampers' full friction torque, E_ref for a closed-loop damping ratio of 0.2 (clipped_optimal::auto_energy_scale)" } else { "the control file" },
                })
            })
        })
        .collect()
}

fn rows_csv(rows: &[Row]) -> anyhow::Result<String> {
    output::csv_string(|w| {
        w.write_record([
            "ring_inertia_factor",
            "strategy",
            "kind",
            "scenario",
            "sensor",
            "peak_nm",
            "rms_nm",
            "peak_abs_nm",
            "operating_nm",
            "time_above_s",
            "max_slip_rad_s",
            "coil_energy_j",
            "switches",
            "peak_vs_passive",
        ])?;
        let mut f = Fields::default();
        for r in rows {
            f.plain(w, r.ring_inertia_factor)?;
            w.write_field(&r.strategy)?;
            w.write_field(&r.kind)?;
            w.write_field(&r.scenario)?;
            w.write_field(&r.sensor)?;
            for x in [r.peak_nm, r.rms_nm, r.peak_abs_nm, r.operating_nm] {
                f.number(w, x)?;
            }
            f.optional(w, r.time_above_s)?;
            f.number(w, r.max_slip_rad_s)?;
            f.optional(w, r.coil_energy_j)?;
            w.write_field(r.switches.to_string())?;
            f.optional(w, r.peak_vs_passive)?;
            f.end(w)?;
        }
        Ok(())
    })
}

/// The file stem of a run's histories.
fn stem(case: &Case<'_>, strategy: &str, study: bool) -> String {
    let mut s = format!("run--{}--{}", case.scenario.name, strategy);
    if study {
        s.push_str(&format!("--x{}", case.factor));
    }
    s
}

/// One run's histories: every model sensor, the amplifier commands, the coil currents, the
/// slips and the strategy's diagnostics (held from their sampling instant), per recorded time.
fn history_csv(model: &Model, d: &Done) -> anyhow::Result<String> {
    let h = &d.history;
    output::csv_string(|w| {
        let mut header = vec!["time_s".to_string()];
        header.extend(h.history.sensors.iter().map(|(n, _)| n.clone()));
        for dm in &model.dampers {
            header.push(format!("setpoint_{}_a", dm.name));
            header.push(format!("current_{}_a", dm.name));
            header.push(format!("slip_{}_rad_s", dm.name));
        }
        header.extend(h.diagnostics.iter().map(|(n, _)| n.clone()));
        w.write_record(&header)?;
        let mut f = Fields::default();
        let mut sample = 0;
        for (k, &t) in h.history.time_s.iter().enumerate() {
            while sample + 1 < h.sample_time_s.len() && h.sample_time_s[sample + 1] <= t {
                sample += 1;
            }
            f.number(w, t)?;
            for (_, y) in &h.history.sensors {
                f.number(w, y[k])?;
            }
            for j in 0..model.dampers.len() {
                f.number(w, h.setpoint_a[j][k])?;
                f.number(w, h.history.coil_current_a[j][k])?;
                f.number(w, h.history.slip_rad_s[j][k])?;
            }
            // A diagnostic without a value (NaN: scheduled's frequency before its first lock,
            // docs/output-files.md) is an empty field, never "NaN".
            for (_, y) in &h.diagnostics {
                f.optional(w, y.get(sample).copied().filter(|v| v.is_finite()))?;
            }
            f.end(w)?;
        }
        Ok(())
    })
}

fn history_json(case: &Case<'_>, d: &Done, rows: &[&Row]) -> anyhow::Result<String> {
    let h = &d.history;
    Ok(serde_json::to_string(&json!({
        "strategy": d.strategy,
        "kind": d.kind,
        "scenario": case.scenario,
        "ring_inertia_factor": case.factor,
        "drive": case.setup.drive,
        "dt_s": case.dt_s,
        "record_every": case.record_every,
        "metrics": rows,
        "faults": d.faults,
        "switches": h.switches,
        "coil_energy_j": h.coil_energy_j,
        "energy": h.history.energy,
        "time_s": h.history.time_s,
        "sensors": h.history.sensors,
        "setpoint_a": h.setpoint_a,
        "coil_current_a": h.history.coil_current_a,
        "slip_rad_s": h.history.slip_rad_s,
        "sample_time_s": h.sample_time_s,
        "diagnostics": h.diagnostics,
    }))?)
}

/// Write every file into `args.out`; the names written.
#[allow(clippy::too_many_arguments)]
pub fn write(
    args: &ControlArgs,
    model: &Model,
    control: &ControlFile,
    cases: &[Case<'_>],
    done: &[Done],
    rows: &[Row],
    failed: &[String],
    reference: &str,
    study: bool,
) -> anyhow::Result<Vec<String>> {
    let mut files = vec![
        OutputFile::new("control_runs.csv", rows_csv(rows)?),
        OutputFile::new(
            "control_runs.json",
            serde_json::to_string_pretty(&summary(model, control, rows, failed, reference))?,
        ),
    ];
    let reference_name = reference;
    for d in done {
        let case = &cases[d.case];
        let base = stem(case, &d.strategy, study);
        let own: Vec<&Row> = rows
            .iter()
            .filter(|r| {
                r.strategy == d.strategy
                    && r.scenario == case.scenario.name
                    && r.ring_inertia_factor == case.factor
            })
            .collect();
        files.push(OutputFile::new(
            format!("{base}.csv"),
            history_csv(case.model, d)?,
        ));
        files.push(OutputFile::new(
            format!("{base}.json"),
            history_json(case, d, &own)?,
        ));
        files.push(OutputFile::new(
            format!("{base}.svg"),
            figures::history_svg(case, d, reference_name)?,
        ));
    }
    files.push(OutputFile::new(
        "comparison.svg",
        figures::comparison_svg(model, rows, reference_name)?,
    ));
    if study {
        let ring: Vec<&Row> = rows.iter().filter(|r| r.sensor == reference_name).collect();
        let inertia = |f: f64| {
            model
                .dampers
                .first()
                .map_or(f64::NAN, |d| d.ring_inertia_kg_m2 * f)
        };
        let csv = output::csv_string(|w| {
            w.write_record([
                "ring_inertia_factor",
                "ring_inertia_kg_m2",
                "strategy",
                "scenario",
                "sensor",
                "peak_nm",
                "peak_vs_passive",
                "reduction",
            ])?;
            let mut f = Fields::default();
            for r in &ring {
                f.plain(w, r.ring_inertia_factor)?;
                f.number(w, inertia(r.ring_inertia_factor))?;
                w.write_field(&r.strategy)?;
                w.write_field(&r.scenario)?;
                w.write_field(&r.sensor)?;
                f.number(w, r.peak_nm)?;
                f.optional(w, r.peak_vs_passive)?;
                f.optional(w, r.peak_vs_passive.map(|v| 1.0 - v))?;
                f.end(w)?;
            }
            Ok(())
        })?;
        let json_rows: Vec<serde_json::Value> = ring
            .iter()
            .map(|r| {
                json!({
                    "ring_inertia_factor": r.ring_inertia_factor,
                    "ring_inertia_kg_m2": inertia(r.ring_inertia_factor),
                    "strategy": r.strategy, "scenario": r.scenario, "sensor": r.sensor,
                    "peak_nm": r.peak_nm, "peak_vs_passive": r.peak_vs_passive,
                    "reduction": r.peak_vs_passive.map(|v| 1.0 - v),
                })
            })
            .collect();
        files.push(OutputFile::new("ring_inertia.csv", csv));
        files.push(OutputFile::new(
            "ring_inertia.json",
            serde_json::to_string_pretty(&json!({
                "model": model.name, "sensor": reference_name,
                "reduction": "1 - peak / peak of the passive 0 A train at the same ring inertia",
                "rows": json_rows,
            }))?,
        ));
        files.push(OutputFile::new(
            "ring_inertia.svg",
            figures::ring_inertia_svg(model, &ring, reference_name)?,
        ));
    }
    output::write_all(&args.out, &files)?;
    let mut names: Vec<String> = files
        .iter()
        .map(|f| f.name.clone())
        .filter(|n| !n.starts_with("run--"))
        .collect();
    names.push(format!(
        "{} run histories (run--*.csv, .json, .svg)",
        done.len()
    ));
    Ok(names)
}
