//! `tordyn tune MODEL --target F1,F2 [--write OUT.toml]`: tune the model to measured natural
//! frequencies (paper sec. 5, after Laschet 1988).

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use tordyn_core::tune::{tune, Parameter, TuneError, TuneOptions};

use super::load_model;
use crate::{InputError, Rings, Structure};

#[derive(Args)]
pub struct TuneArgs {
    /// Model file (TOML).
    pub model: PathBuf,
    /// Measured elastic natural frequencies to meet, Hz, ascending (e.g. 54.4,112.7).
    #[arg(long, value_delimiter = ',', required = true, value_parser = super::values::natural_frequency_hz)]
    pub target: Vec<f64>,
    /// Structural model used for the frequencies.
    #[arg(long = "model", value_enum, default_value_t = Structure::Hybrid)]
    pub structure: Structure,
    /// Damper rings free or locked while tuning.
    #[arg(long, value_enum, default_value_t = Rings::Free)]
    pub rings: Rings,
    /// Also let rigid-body inertias change where a target mode's kinetic energy dominates.
    #[arg(long)]
    pub inertia: bool,
    /// Write the tuned model here, keeping the layout and comments of the input.
    #[arg(long, value_name = "OUT.toml")]
    pub write: Option<PathBuf>,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: &TuneArgs) -> anyhow::Result<()> {
    let model = load_model(&args.model)?;
    let options = TuneOptions {
        structure: args.structure.core(),
        rings: args.rings.core(),
        inertia: args.inertia,
        ..TuneOptions::default()
    };
    let tuning = match tune(&model, &args.target, &options) {
        Ok(t) => t,
        Err(
            e @ (TuneError::BadTargets(_)
            | TuneError::TooFewModes { .. }
            | TuneError::NoParameter { .. }
            | TuneError::Unreachable { .. }),
        ) => return Err(InputError(format!("cannot tune {}: {e}", args.model.display())).into()),
        Err(e) => return Err(e).context("tuning failed"),
    };
    if let Some(out) = &args.write {
        let text = std::fs::read_to_string(&args.model)?;
        let edited = edit_model(&text, &tuning.changes)
            .with_context(|| format!("cannot edit {}", args.model.display()))?;
        // The written file must itself be a valid model that meets the targets.
        tordyn_core::parse_model(&edited, &out.display().to_string())
            .context("the edited model does not validate")?;
        crate::output::write_all_to(out, &edited)?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&tuning)?);
        return Ok(());
    }
    println!(
        "{} tuned in {} Newton iterations ({} model):",
        model.name,
        tuning.iterations,
        args.structure.core().as_str()
    );
    println!(
        "{:>4}  {:>12}  {:>12}  {:>12}",
        "mode", "target [Hz]", "before [Hz]", "after [Hz]"
    );
    for (i, ((t, b), a)) in tuning
        .targets_hz
        .iter()
        .zip(&tuning.before_hz)
        .zip(&tuning.after_hz)
        .enumerate()
    {
        println!("{:>4}  {t:>12.4}  {b:>12.4}  {a:>12.4}", i + 1);
    }
    println!("changed (element with the largest modal energy of each target mode):");
    for c in &tuning.changes {
        println!(
            "  mode {}: {} {} {:.6} -> {:.6} (x{:.4})",
            c.for_mode, c.name, c.key, c.before, c.after, c.factor
        );
    }
    if let Some(out) = &args.write {
        println!("wrote {}", out.display());
    }
    Ok(())
}

/// Apply the changes to the model text with toml_edit, so comments and layout survive.
fn edit_model(
    text: &str,
    changes: &[tordyn_core::tune::ParameterChange],
) -> anyhow::Result<String> {
    let mut doc: toml_edit::DocumentMut = text.parse()?;
    for c in changes {
        let table = match c.parameter {
            Parameter::ShaftStiffness(_) => "shaft",
            Parameter::CouplingStiffness(_) => "coupling",
            Parameter::RigidBodyInertia(_) => "rigid_body",
        };
        let array = doc
            .get_mut(table)
            .and_then(|t| t.as_array_of_tables_mut())
            .with_context(|| format!("no [[{table}]] in the file"))?;
        let entry = array
            .iter_mut()
            .find(|t| t.get("name").and_then(|n| n.as_str()) == Some(c.name.as_str()))
            .with_context(|| format!("no [[{table}]] named `{}`", c.name))?;
        entry[c.key] = toml_edit::value(c.after);
    }
    Ok(doc.to_string())
}
