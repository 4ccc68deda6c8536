//! `tordyn compare MODEL`: hybrid (exact) against FEM natural frequencies, and the FEM error
//! as the mesh is refined.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use serde::Serialize;
use tordyn_core::modal::{analyze_modes, ModeOptions, StructuralModel};
use tordyn_core::model::MeshSettings;

use super::load_model;
use crate::output::{self, OutputFile};
use crate::{InputError, Rings};

#[derive(Args)]
pub struct CompareArgs {
    /// Model file (TOML).
    pub model: PathBuf,
    /// Number of modes compared, rigid-body modes included.
    #[arg(long, default_value_t = 8, value_parser = clap::builder::TypedValueParser::map(clap::value_parser!(u16).range(2..=1000), usize::from))]
    pub count: usize,
    /// Damper rings free or locked.
    #[arg(long, value_enum, default_value_t = Rings::Free)]
    pub rings: Rings,
    /// Print the comparison as JSON.
    #[arg(long)]
    pub json: bool,
    /// Write compare.csv, compare.json and compare.svg (FEM error against mesh density) into DIR.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// One mode compared.
#[derive(Serialize)]
pub struct ModeComparison {
    /// The mode's name, as in every command: its elastic number, or `rigid-N`.
    pub mode: String,
    pub rigid: bool,
    pub hybrid_hz: f64,
    pub fem_hz: f64,
    /// (FEM - hybrid) / hybrid; null for the rigid mode.
    pub relative_difference: Option<f64>,
}

/// FEM errors on one mesh of the refinement study.
#[derive(Serialize)]
pub struct MeshLevel {
    pub elements_per_segment: usize,
    pub nodes: usize,
    /// Relative error of each elastic mode against the hybrid model.
    pub relative_errors: Vec<f64>,
}

/// Result of `tordyn compare`.
#[derive(Serialize)]
pub struct Comparison {
    pub model: String,
    pub rings: &'static str,
    pub fem_nodes: usize,
    pub modes: Vec<ModeComparison>,
    pub refinement: Vec<MeshLevel>,
    /// Observed convergence order between the two finest meshes, per elastic mode; None
    /// (JSON null) where an error is at rounding level (a lumped train's FEM is exact).
    pub observed_order: Vec<Option<f64>>,
    /// No continuous shaft: the finite elements and the exact model are the same lumped
    /// equations, with nothing to converge.
    pub lumped: bool,
}

pub fn run(args: &CompareArgs) -> anyhow::Result<()> {
    if args.count < 2 {
        return Err(InputError("--count must be at least 2".into()).into());
    }
    let model = load_model(&args.model)?;
    let rings = args.rings.core();
    let base = ModeOptions {
        count: args.count,
        rings,
        damped: false,
        ..ModeOptions::default()
    };
    let hybrid = analyze_modes(
        &model,
        &ModeOptions {
            structure: StructuralModel::Hybrid,
            ..base.clone()
        },
    )
    .context("hybrid modal analysis failed")?;
    let fem = analyze_modes(&model, &base).context("FEM modal analysis failed")?;
    let modes: Vec<ModeComparison> = hybrid
        .modes
        .iter()
        .zip(&fem.modes)
        .map(|(h, f)| ModeComparison {
            mode: h.label(),
            rigid: h.rigid,
            hybrid_hz: h.frequency_hz,
            fem_hz: f.frequency_hz,
            relative_difference: (!h.rigid)
                .then(|| (f.frequency_hz - h.frequency_hz) / h.frequency_hz),
        })
        .collect();
    let elastic: Vec<f64> = hybrid
        .modes
        .iter()
        .filter(|m| !m.rigid)
        .map(|m| m.frequency_hz)
        .take(5)
        .collect();
    let mut refinement = Vec::new();
    for n in [1, 2, 4, 8, 16, 32] {
        let mesh = MeshSettings {
            max_element_length_m: f64::INFINITY,
            elements_per_segment: n,
            mass: model.mesh.mass,
        };
        let level = analyze_modes(
            &model,
            &ModeOptions {
                mesh: Some(mesh),
                ..base.clone()
            },
        )?;
        let fem_elastic = level
            .modes
            .iter()
            .filter(|m| !m.rigid)
            .map(|m| m.frequency_hz);
        refinement.push(MeshLevel {
            elements_per_segment: n,
            nodes: level.nodes,
            relative_errors: fem_elastic
                .zip(&elastic)
                .map(|(f, h)| (f - h) / h)
                .collect(),
        });
    }
    let [.., coarse, fine] = &refinement[..] else {
        unreachable!("six meshes")
    };
    let observed_order = coarse
        .relative_errors
        .iter()
        .zip(&fine.relative_errors)
        .map(|(a, b)| {
            // Below ~100 ulp the difference is the two eigen-solvers' rounding, not the mesh.
            let rounding = 100.0 * f64::EPSILON;
            (a.abs() > rounding && b.abs() > rounding).then(|| (a / b).abs().log2())
        })
        .collect();
    let result = Comparison {
        model: model.name.clone(),
        rings: hybrid.rings,
        fem_nodes: fem.nodes,
        modes,
        refinement,
        observed_order,
        lumped: model.shafts.is_empty(),
    };
    let json = serde_json::to_string_pretty(&result)?;
    if let Some(dir) = &args.out {
        let files = vec![
            OutputFile::new("compare.csv", compare_csv(&result)?),
            OutputFile::new("compare.json", json.clone()),
            OutputFile::new(
                "compare.svg",
                output::plot::convergence_svg(&result, &elastic)?,
            ),
        ];
        output::write_all(dir, &files)?;
    }
    if args.json {
        println!("{json}");
        return Ok(());
    }
    println!(
        "{} - hybrid (exact) against FEM ({} nodes), rings {}",
        result.model, result.fem_nodes, result.rings
    );
    println!(
        "{:>7}  {:>12}  {:>12}  {:>12}",
        "mode", "hybrid [Hz]", "FEM [Hz]", "rel. diff"
    );
    for m in &result.modes {
        let diff = m
            .relative_difference
            .map_or("-".to_string(), |d| format!("{d:.3e}"));
        println!(
            "{:>7}  {:>12.4}  {:>12.4}  {:>12}",
            m.mode, m.hybrid_hz, m.fem_hz, diff
        );
    }
    if result.lumped {
        println!(
            "no continuous shaft: the FEM and the exact model are the same lumped equations \
             (differences at rounding), no mesh convergence to observe"
        );
    } else {
        let orders: Vec<String> = result
            .observed_order
            .iter()
            .map(|p| p.map_or("- (at rounding)".into(), |p| format!("{p:.2}")))
            .collect();
        println!(
            "observed FEM convergence order (16 -> 32 elements per segment): {}",
            orders.join(", ")
        );
    }
    if let Some(dir) = &args.out {
        println!(
            "wrote compare.csv, compare.json, compare.svg to {}",
            dir.display()
        );
    }
    Ok(())
}

fn compare_csv(c: &Comparison) -> anyhow::Result<String> {
    output::csv_string(|w| {
        w.write_record([
            "mode",
            "rigid",
            "hybrid_hz",
            "fem_hz",
            "relative_difference",
        ])?;
        for m in &c.modes {
            w.write_record([
                m.mode.clone(),
                m.rigid.to_string(),
                format!("{:.12e}", m.hybrid_hz),
                format!("{:.12e}", m.fem_hz),
                m.relative_difference
                    .map_or(String::new(), |d| format!("{d:.6e}")),
            ])?;
        }
        Ok(())
    })
}
