//! `tordyn modes MODEL`: natural frequencies, mode shapes, energies, damping ratios.

use std::path::PathBuf;

use clap::Args;
use tordyn_core::modal::{analyze_modes, ModalAnalysis, ModeOptions};
use tordyn_core::Model;

use super::load_model;
use crate::output::{self, OutputFile};
use crate::{InputError, Rings, Structure};

#[derive(Args)]
pub struct ModesArgs {
    /// Model file (TOML).
    pub model: PathBuf,
    /// Structural model: finite elements or exact continuous macro-elements.
    #[arg(long = "model", value_enum, default_value_t = Structure::Hybrid)]
    pub structure: Structure,
    /// Damper rings free (not part of the undamped problem) or locked to their stations.
    #[arg(long, value_enum, default_value_t = Rings::Free)]
    pub rings: Rings,
    /// Number of modes, rigid-body modes included.
    #[arg(long, default_value_t = 10, value_parser = clap::builder::TypedValueParser::map(clap::value_parser!(u16).range(1..=1000), usize::from))]
    pub count: usize,
    /// Print the results as JSON to standard output instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Write modes.csv, mode_shapes.csv, energies.csv, modes.json and modes.svg into DIR.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// Most mode-shape values one `modes` run computes and writes: 5e7 (~1 GB of CSV).
pub const MAX_SHAPE_VALUES: f64 = 5e7;

pub fn run(args: &ModesArgs) -> anyhow::Result<()> {
    if args.count == 0 {
        return Err(InputError("--count must be at least 1".into()).into());
    }
    let model = load_model(&args.model)?;
    // The shapes go to mode_shapes.csv (one row per node, one column per mode) and into the
    // JSON: bound their size before computing them.
    let nodes: f64 = 1.0
        + model
            .links
            .iter()
            .map(|l| match l.element {
                tordyn_core::model::ElementId::Shaft(i) => {
                    model.mesh.elements_for(model.shafts[i].length_m) as f64
                }
                tordyn_core::model::ElementId::Coupling(_) => 1.0,
            })
            .sum::<f64>();
    tordyn_core::limits::check(
        "the mode-shape values (nodes x modes)",
        nodes * args.count as f64,
        MAX_SHAPE_VALUES,
        "ask for fewer modes (--count) or use a coarser [mesh]",
    )
    .map_err(|e| InputError(e.to_string()))?;
    let options = ModeOptions {
        structure: args.structure.core(),
        count: args.count,
        rings: args.rings.core(),
        ..ModeOptions::default()
    };
    let modal = analyze_modes(&model, &options).map_err(super::modal_error)?;
    check_finite(&modal)?;
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "model": model.name,
        "structural_model": modal.structural_model,
        "rings": modal.rings,
        "mass": modal.mass,
        "nodes": modal.nodes,
        "modes": modal.modes,
        "stations": modal.stations,
        "node_positions_m": modal.node_positions_m,
    }))?;
    if let Some(dir) = &args.out {
        // Everything is rendered first; files are written only when all of it succeeded.
        let files = vec![
            OutputFile::new("modes.csv", output::modes_csv(&modal)?),
            OutputFile::new("mode_shapes.csv", output::mode_shapes_csv(&modal)?),
            OutputFile::new("energies.csv", output::energies_csv(&modal)?),
            OutputFile::new("modes.json", json.clone()),
            OutputFile::new("modes.svg", output::plot::mode_shapes_svg(&model, &modal)?),
        ];
        output::write_all(dir, &files)?;
    }
    if args.json {
        println!("{json}");
    } else {
        print_table(&model, &modal);
        if let Some(dir) = &args.out {
            println!(
                "wrote modes.csv, mode_shapes.csv, energies.csv, modes.json, modes.svg to {}",
                dir.display()
            );
        }
    }
    Ok(())
}

fn check_finite(modal: &ModalAnalysis) -> anyhow::Result<()> {
    for m in &modal.modes {
        let ok = m.frequency_hz.is_finite()
            && m.modal_inertia_kg_m2.is_finite()
            && m.shape.iter().all(|v| v.is_finite());
        if !ok {
            anyhow::bail!(
                "mode {} is not finite: numerical failure, nothing written",
                m.label()
            );
        }
    }
    Ok(())
}

fn print_table(model: &Model, modal: &ModalAnalysis) {
    let structure = match modal.structural_model {
        "hybrid" => "hybrid model (exact continuous elements)".to_string(),
        _ => format!("FEM, {} nodes, {} mass", modal.nodes, modal.mass),
    };
    println!("{} - {structure}, damper rings {}", model.name, modal.rings);
    println!(
        "{:>7}  {:>10}  {:>5}  {:>9}  {:>12}  largest strain energy",
        "mode", "f [Hz]", "rigid", "zeta [-]", "J_mod [kgm2]"
    );
    for m in &modal.modes {
        let zeta = m
            .damping_ratio
            .map_or("-".to_string(), |z| format!("{z:.5}"));
        let strain = m
            .strain_energy
            .as_ref()
            .and_then(|s| s.iter().max_by(|a, b| a.fraction.total_cmp(&b.fraction)))
            .map_or("-".to_string(), |s| {
                format!("{} ({:.0} %)", s.name, 100.0 * s.fraction)
            });
        println!(
            "{:>7}  {:>10.3}  {:>5}  {:>9}  {:>12.5e}  {strain}",
            m.label(),
            m.frequency_hz,
            if m.rigid { "yes" } else { "no" },
            zeta,
            m.modal_inertia_kg_m2
        );
    }
}
