//! `tordyn damper MODEL --out DIR`: the paper's Fig. 4 (M_F(i), d(i)) and Fig. 5 (damper torque
//! against slip speed for constant currents) for every characteristic in the model.

use std::path::PathBuf;

use clap::Args;
use tordyn_core::damper::{Characteristic, TorqueLaw};

use super::load_model;
use crate::output::plot::chart::{self, Axes, Series};
use crate::output::{self, OutputFile};
use crate::InputError;

#[derive(Args)]
pub struct DamperArgs {
    /// Model file (TOML).
    pub model: PathBuf,
    /// Currents of the torque characteristics (Fig. 5), A, comma list [default: round steps
    /// over the range the dampers admit, as the study's; e.g. 0,0.5,1,1.5 up to 1.5 A].
    #[arg(long, value_delimiter = ',', value_name = "A,...", value_parser = super::values::current_a)]
    pub currents: Vec<f64>,
    /// Largest slip speed of Fig. 5, rad/s.
    #[arg(long, default_value_t = 10.0, value_parser = super::values::slip_rad_s)]
    pub max_slip: f64,
    /// Print damper.json's contents to standard output instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Output directory for damper.json, damper_characteristic.{csv,svg} and
    /// damper_torque.{csv,svg} (optional with --json).
    #[arg(long, value_name = "DIR", required_unless_present = "json")]
    pub out: Option<PathBuf>,
}

type Points = Vec<(f64, f64)>;

pub fn run(args: &DamperArgs) -> anyhow::Result<()> {
    let model = load_model(&args.model)?;
    if model.characteristics.is_empty() {
        return Err(InputError(format!(
            "{} has no [[characteristic]]",
            args.model.display()
        ))
        .into());
    }
    let currents = if args.currents.is_empty() {
        super::study::default_currents_a(&model)
    } else {
        args.currents.clone()
    };
    if !(args.max_slip > 0.0 && args.max_slip.is_finite())
        || currents.iter().any(|i| !(*i >= 0.0 && i.is_finite()))
    {
        return Err(InputError("--max-slip must be > 0 and --currents >= 0".into()).into());
    }
    let mut char_rows = vec![vec![
        "characteristic".to_string(),
        "current_a".into(),
        "friction_torque_nm".into(),
        "viscous_damping_nms_per_rad".into(),
        "extrapolated".into(),
    ]];
    let mut torque_rows = vec![vec![
        "characteristic".to_string(),
        "current_a".into(),
        "slip_speed_rad_s".into(),
        "damper_torque_nm".into(),
        "extrapolated".into(),
    ]];
    let mut panels = Vec::new();
    let mut torque_panels = Vec::new();
    let mut json = Vec::new();
    for table in &model.characteristics {
        let c = Characteristic::new(table);
        let mut at_currents = Vec::new();
        let i_last = table.current_a[table.current_a.len() - 1];
        let i_max = if table.extrapolate {
            currents.iter().copied().fold(i_last, f64::max)
        } else {
            i_last
        };
        let n = 200;
        let mut mf = (Vec::new(), Vec::new());
        let mut d = (Vec::new(), Vec::new());
        // A uniform grid plus the table's own points (so the CSV holds them exactly).
        let mut grid: Vec<f64> = (0..=n)
            .map(|k| table.current_a[0] + (i_max - table.current_a[0]) * k as f64 / n as f64)
            .chain(table.current_a.iter().copied())
            .collect();
        grid.sort_by(f64::total_cmp);
        grid.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
        for &i in &grid {
            let (f, v) = (c.friction_torque_nm(i)?, c.viscous_damping_nms_per_rad(i)?);
            char_rows.push(vec![
                table.name.clone(),
                format!("{i:.6}"),
                format!("{:.6e}", f.value),
                format!("{:.6e}", v.value),
                f.extrapolated.to_string(),
            ]);
            let (target_f, target_d) = if f.extrapolated {
                (&mut mf.1, &mut d.1)
            } else {
                (&mut mf.0, &mut d.0)
            };
            target_f.push((i, f.value));
            target_d.push((i, v.value));
        }
        // Extrapolated parts start at the table's last point so the curves join.
        if !mf.1.is_empty() {
            mf.1.insert(0, (i_last, c.friction_torque_nm(i_last)?.value));
            d.1.insert(0, (i_last, c.viscous_damping_nms_per_rad(i_last)?.value));
        }
        let table_points = |ys: &[f64]| Series {
            label: "identified (table)".into(),
            points: table
                .current_a
                .iter()
                .copied()
                .zip(ys.iter().copied())
                .collect(),
            dashed: false,
            markers: true,
            color: Some(3),
        };
        let curves = |(inside, outside): (Points, Points), ys: &[f64]| {
            let mut v = vec![Series {
                label: "interpolated".into(),
                points: inside,
                dashed: false,
                markers: false,
                color: Some(0),
            }];
            if !outside.is_empty() {
                v.push(Series {
                    label: "extrapolated".into(),
                    points: outside,
                    dashed: true,
                    markers: false,
                    color: Some(0),
                });
            }
            v.push(table_points(ys));
            v
        };
        panels.push((
            Axes::new(
                format!("{}: friction torque M_F(i) (paper Fig. 4a)", table.name),
                "Coil current i [A]",
                "Friction torque M_F [N m]",
            ),
            curves(mf, &table.friction_torque_nm),
        ));
        panels.push((
            Axes::new(
                format!("{}: viscous coefficient d(i) (paper Fig. 4b)", table.name),
                "Coil current i [A]",
                "Viscous coefficient d [N m s/rad]",
            ),
            curves(d, &table.viscous_damping_nms_per_rad),
        ));
        let mut series = Vec::new();
        for &i in &currents {
            let (Ok(f), Ok(v)) = (c.friction_torque_nm(i), c.viscous_damping_nms_per_rad(i)) else {
                eprintln!(
                    "note: {} A lies outside `{}` and is not extrapolated: skipped",
                    i, table.name
                );
                continue;
            };
            let extrapolated = f.extrapolated || v.extrapolated;
            at_currents.push(serde_json::json!({
                "current_a": i,
                "friction_torque_nm": f.value,
                "viscous_damping_nms_per_rad": v.value,
                "extrapolated": extrapolated,
            }));
            let pts: Vec<(f64, f64)> = (-200..=200)
                .map(|k| {
                    let slip = args.max_slip * k as f64 / 200.0;
                    let m = -TorqueLaw::Bingham.torque_nm(f.value, v.value, slip, 0.0);
                    torque_rows.push(vec![
                        table.name.clone(),
                        format!("{i}"),
                        format!("{slip:.6}"),
                        format!("{m:.6e}"),
                        extrapolated.to_string(),
                    ]);
                    (slip, m)
                })
                .collect();
            let label = format!(
                "i = {} A{}",
                output::current_label(i),
                if extrapolated { " (extrapolated)" } else { "" }
            );
            series.push(Series {
                label,
                points: pts,
                dashed: extrapolated,
                markers: false,
                color: None,
            });
        }
        json.push(serde_json::json!({
            "characteristic": table.name,
            "dampers": model
                .dampers
                .iter()
                .filter(|d| std::ptr::eq(&model.characteristics[d.characteristic], table))
                .map(|d| d.name.as_str())
                .collect::<Vec<_>>(),
            "table": {
                "current_a": table.current_a,
                "friction_torque_nm": table.friction_torque_nm,
                "viscous_damping_nms_per_rad": table.viscous_damping_nms_per_rad,
            },
            "extrapolate": table.extrapolate,
            "max_admissible_current_a": c.max_admissible_current_a(),
            "torque_law": "eq. (2.1): -M_D = M_F(i) sign(dOmega) + d(i) dOmega",
            "at_currents": at_currents,
        }));
        torque_panels.push((
            Axes::new(
                format!("{}: damper torque, eq. (2.1) (paper Fig. 5)", table.name),
                "Slip speed dOmega = Omega_shaft - Omega_ring [rad/s]",
                "Damper torque -M_D [N m]",
            ),
            series,
        ));
    }
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "model": model.name,
        "max_slip_rad_s": args.max_slip,
        "characteristics": json,
    }))?;
    let files = vec![
        OutputFile::new("damper.json", format!("{json}\n")),
        OutputFile::new("damper_characteristic.csv", rows_csv(&char_rows)?),
        OutputFile::new(
            "damper_characteristic.svg",
            chart::svg((1100, 480 * model.characteristics.len() as u32), 2, &panels)?,
        ),
        OutputFile::new("damper_torque.csv", rows_csv(&torque_rows)?),
        OutputFile::new(
            "damper_torque.svg",
            chart::svg(
                (900, 560 * model.characteristics.len() as u32),
                1,
                &torque_panels,
            )?,
        ),
    ];
    if output::deliver(
        args.out.as_deref(),
        &files,
        args.json.then_some(json.as_str()),
    )? {
        output::say_wrote(
            "damper.json, damper_characteristic.csv/.svg and damper_torque.csv/.svg",
            args.out.as_deref(),
        );
    }
    Ok(())
}

fn rows_csv(rows: &[Vec<String>]) -> anyhow::Result<String> {
    output::csv_string(|w| {
        for r in rows {
            w.write_record(r)?;
        }
        Ok(())
    })
}
